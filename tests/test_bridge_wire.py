"""On the wire the bridge is ROS 2: every message's CDR bytes are rosbags' (rosbag2's own serialisation,
with ROS 2 Humble's and Jazzy's message definitions), in XCDR1 as ROS 2 sends them, and DDS stays on loopback
unless a user names a network."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from tb3rl.bridge import messages as m
from tb3rl.bridge.config import DdsConfig
from tb3rl.bridge.dds import DEFAULT_QOS, SENSOR_QOS, Participant, network_uri, topic_name
from tb3rl.bridge.recording import Recorder, float_array, read_bag
from tb3rl.errors import ConfigError

STORES = [Stores.ROS2_HUMBLE, Stores.ROS2_JAZZY]
F32 = np.float32


def _header(ts: object, T: dict) -> object:
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=12, nanosec=345), frame_id="odom")


def _pairs(ts: object) -> list[tuple[object, object, str]]:
    """(ours, rosbags', ROS type) for every message the bridge sends or reads, with awkward values."""
    T = ts.types
    ours_header = m.Header(stamp=m.Time(sec=12, nanosec=345), frame_id="odom")
    ranges = [float(F32(0.12 + 0.01 * k)) for k in range(360)]
    ranges[7] = math.inf
    v = T["geometry_msgs/msg/Vector3"]
    point, quaternion = (1.5, -2.25, 0.0), (0.0, 0.0, math.sin(0.3), math.cos(0.3))
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](*point), orientation=T["geometry_msgs/msg/Quaternion"](*quaternion)
    )
    ours_pose = m.Pose(position=m.Point(*point), orientation=m.Quaternion(*quaternion))
    twist = T["geometry_msgs/msg/Twist"](linear=v(x=0.15, y=0.0, z=0.0), angular=v(x=0.0, y=0.0, z=-1.5))
    ours_twist = m.Twist(linear=m.Vector3(x=0.15), angular=m.Vector3(z=-1.5))
    covariance = [0.001 * k for k in range(36)]
    scan_args = {"angle_min": 0.0, "angle_max": float(F32(2 * math.pi - math.pi / 180))}
    scan_args |= {"angle_increment": float(F32(math.pi / 180)), "time_increment": float(F32(0.2 / 360))}
    scan_args |= {"scan_time": float(F32(0.2)), "range_min": float(F32(0.12)), "range_max": float(F32(3.5))}
    return [
        (
            m.LaserScan(header=ours_header, ranges=ranges, intensities=[1.0, 2.0], **scan_args),
            T["sensor_msgs/msg/LaserScan"](
                header=_header(ts, T),
                ranges=np.array(ranges, F32),
                intensities=np.array([1.0, 2.0], F32),
                **scan_args,
            ),
            "sensor_msgs/msg/LaserScan",
        ),
        (
            m.Odometry(
                header=ours_header,
                child_frame_id="base_footprint",
                pose=m.PoseWithCovariance(pose=ours_pose, covariance=covariance),
                twist=m.TwistWithCovariance(twist=ours_twist, covariance=covariance),
            ),
            T["nav_msgs/msg/Odometry"](
                header=_header(ts, T),
                child_frame_id="base_footprint",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.array(covariance)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.array(covariance)),
            ),
            "nav_msgs/msg/Odometry",
        ),
        (ours_twist, twist, "geometry_msgs/msg/Twist"),
        (
            m.TwistStamped(header=ours_header, twist=ours_twist),
            T["geometry_msgs/msg/TwistStamped"](header=_header(ts, T), twist=twist),
            "geometry_msgs/msg/TwistStamped",
        ),
        (
            m.PoseStamped(header=ours_header, pose=ours_pose),
            T["geometry_msgs/msg/PoseStamped"](header=_header(ts, T), pose=pose),
            "geometry_msgs/msg/PoseStamped",
        ),
        (
            m.PoseWithCovarianceStamped(
                header=ours_header, pose=m.PoseWithCovariance(pose=ours_pose, covariance=covariance)
            ),
            T["geometry_msgs/msg/PoseWithCovarianceStamped"](
                header=_header(ts, T),
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.array(covariance)),
            ),
            "geometry_msgs/msg/PoseWithCovarianceStamped",
        ),
        (
            m.Clock(clock=m.Time(sec=12, nanosec=345)),
            T["rosgraph_msgs/msg/Clock"](clock=T["builtin_interfaces/msg/Time"](sec=12, nanosec=345)),
            "rosgraph_msgs/msg/Clock",
        ),
        (
            float_array([0.5, -1.0, 2.0], "q_values"),
            T["std_msgs/msg/Float32MultiArray"](
                layout=T["std_msgs/msg/MultiArrayLayout"](
                    dim=[T["std_msgs/msg/MultiArrayDimension"](label="q_values", size=3, stride=3)], data_offset=0
                ),
                data=np.array([0.5, -1.0, 2.0], F32),
            ),
            "std_msgs/msg/Float32MultiArray",
        ),
    ]


@pytest.mark.parametrize("store", STORES, ids=["humble", "jazzy"])
def test_every_message_is_byte_for_byte_what_rosbags_serialises(store: Stores) -> None:
    ts = get_typestore(store)
    for ours, theirs, ros_type in _pairs(ts):
        assert m.ROS_TYPES[type(ours)] == ros_type
        payload = ours.serialize()
        assert payload == bytes(ts.serialize_cdr(theirs, ros_type)), ros_type
        assert payload[:2] == b"\x00\x01"  # CDR_LE: XCDR1, little endian, as ROS 2 sends
        assert type(ours).deserialize(payload) == ours


def test_readers_and_writers_use_ros2s_representation_and_qos() -> None:
    node = Participant(DdsConfig())
    scan = node.writer("scan", m.LaserScan, **SENSOR_QOS)
    command = node.writer("cmd_vel", m.Twist, **DEFAULT_QOS)
    for entity, reliability in ((scan, "BestEffort"), (command, "Reliable")):
        qos = repr(entity.get_qos())
        assert "use_cdrv0_representation=True, use_xcdrv2_representation=False" in qos
        assert f"Reliability.{reliability}" in qos
    assert topic_name(DdsConfig(), "scan") == "rt/scan"
    assert topic_name(DdsConfig(namespace="tb3_0"), "cmd_vel") == "rt/tb3_0/cmd_vel"


def test_the_default_network_is_loopback_only() -> None:
    uri = network_uri(DdsConfig())
    assert '<NetworkInterface name="lo"/>' in uri and "<AllowMulticast>false" in uri
    assert '<Peer address="127.0.0.1"/>' in uri and uri.count("<Peer ") == 1
    real = network_uri(DdsConfig(interface="wlan0", multicast=True, peers=[]))
    assert '<NetworkInterface name="wlan0"/>' in real and "<AllowMulticast>true" in real


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"interface": "lo'/><x"}, "dds.interface"),
        ({"peers": ["example.org"]}, "dds.peers"),
        ({"peers": []}, "at least one peer"),
        ({"namespace": "../x"}, "dds.namespace"),
    ],
)
def test_bad_network_settings_are_one_line(settings: dict, message: str) -> None:
    cfg = DdsConfig(**settings)
    with pytest.raises(ConfigError, match=message):
        network_uri(cfg)
        topic_name(cfg, "scan")


def test_a_recording_reads_back_with_rosbags_and_mcap_ros2(tmp_path: Path) -> None:
    from mcap_ros2.reader import read_ros2_messages

    pairs = _pairs(get_typestore(Stores.ROS2_HUMBLE))
    recorder = Recorder(tmp_path / "bag")
    for step, (ours, _, ros_type) in enumerate(pairs):
        recorder.write(f"/{ros_type.split('/')[-1].lower()}", ours, 1.0 + step * 0.2)
    recorder.close()
    read = list(read_bag(tmp_path / "bag"))
    assert [t for _, t, _ in read] == pytest.approx([1.0 + s * 0.2 for s in range(len(pairs))])
    assert list(read[0][2].ranges[:3]) == pytest.approx(pairs[0][0].ranges[:3])
    (mcap,) = (tmp_path / "bag").glob("*.mcap")
    decoded = {message.channel.topic: message.ros_msg for message in read_ros2_messages(str(mcap))}
    assert decoded["/odometry"].child_frame_id == "base_footprint"
    assert decoded["/twist"].angular.z == -1.5
    assert list(decoded["/float32multiarray"].data) == [0.5, -1.0, 2.0]
