"""A drive's MCAP: rosbag2's layout with ROS 2's message definitions (rosbags), so it opens in Foxglove and
plays with ``ros2 bag play``; and the replay of any such bag through a policy, open loop.

The payloads are the CDR bytes the drive sent and received (the same bytes rosbags serialises, tested), under
the drive's own clock: ``scan``, ``odom``, ``goal_pose``, ``cmd_vel``, and the policy's ``tb3rl/observation``
and ``tb3rl/q_values`` at every step it took.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from tb3rl.bridge.messages import ROS_TYPES, Float32MultiArray, MultiArrayDimension, MultiArrayLayout
from tb3rl.errors import UserInputError

OBSERVATION_TOPIC = "/tb3rl/observation"
Q_VALUES_TOPIC = "/tb3rl/q_values"


def typestore(distro: str = "humble") -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY if distro == "jazzy" else Stores.ROS2_HUMBLE)


def float_array(values: Any, label: str) -> Float32MultiArray:
    data = [float(v) for v in values]
    layout = MultiArrayLayout(dim=[MultiArrayDimension(label=label, size=len(data), stride=len(data))])
    return Float32MultiArray(layout=layout, data=data)


class Recorder:
    """Writes messages (our IDL objects) into ``path`` (a rosbag2 folder holding one .mcap)."""

    def __init__(self, path: Path, distro: str = "humble") -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.store = typestore(distro)
        self.writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, Any] = {}

    def write(self, topic: str, message: Any, seconds: float) -> None:
        msgtype = ROS_TYPES[type(message)]
        if topic not in self.connections:
            self.connections[topic] = self.writer.add_connection(topic, msgtype, typestore=self.store)
        self.writer.write(self.connections[topic], max(int(seconds * 1e9), 0), message.serialize())

    def close(self) -> None:
        self.writer.close()


def read_bag(path: Path, distro: str = "humble") -> Iterator[tuple[str, float, Any]]:
    """(topic, seconds, message) in time order; a message is rosbags' object, with ROS's field names."""
    from rosbags.rosbag2 import Reader

    store = typestore(distro)
    try:
        with Reader(path) as reader:
            for connection, timestamp, raw in reader.messages():
                yield connection.topic, timestamp * 1e-9, store.deserialize_cdr(raw, connection.msgtype)
    except UserInputError:
        raise
    except Exception as error:  # rosbags raises its own types for a damaged or foreign bag
        raise UserInputError(f"bag '{path}' is not a readable rosbag2 folder ({type(error).__name__})") from None
