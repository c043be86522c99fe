"""ROS 2 over DDS without ROS: a Cyclone DDS participant that reads and writes a TurtleBot3's topics.

A ROS 2 node on the same domain and network sees it as another node: topics ``rt/<namespace>/<name>``, the
types of tb3rl.bridge.messages in XCDR1 (the data representation ROS 2 uses), and the QoS the robot's own
nodes use (the LDS driver's best-effort ``scan``, reliable ``cmd_vel``). Where packets go is set by
``CYCLONEDDS_URI``: :func:`network_uri` builds it from the ``dds`` settings, loopback only by default
(interface ``lo``, no multicast, peer 127.0.0.1), so nothing leaves the machine until a user names an interface.
"""

from __future__ import annotations

import ipaddress
import os
import re
import signal
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from tb3rl.bridge.config import DdsConfig
from tb3rl.errors import ConfigError

try:
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.internal import InvalidSample
    from cyclonedds.pub import DataWriter
    from cyclonedds.qos import Policy, Qos
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration
except ImportError:  # the robot extra is not installed
    DomainParticipant = None

_INTERFACE = re.compile(r"[A-Za-z0-9_.:-]{1,32}")
_NAMESPACE = re.compile(r"(/?[A-Za-z][A-Za-z0-9_]*)*")


def require_cyclonedds() -> None:
    if DomainParticipant is None:
        raise ConfigError("the ROS 2 bridge needs the robot extra: pip install 'tb3rl[robot]' (cyclonedds)")


def network_uri(cfg: DdsConfig) -> str:
    """Cyclone's configuration for ``cfg``: the interface, multicast and unicast peers, nothing else."""
    if not _INTERFACE.fullmatch(cfg.interface):
        raise ConfigError(f"dds.interface: '{cfg.interface}' is not an interface name (expected e.g. lo or wlan0)")
    for peer in cfg.peers:
        try:
            ipaddress.ip_address(peer)
        except ValueError:
            raise ConfigError(f"dds.peers: '{peer}' is not an IP address") from None
    if not cfg.multicast and not cfg.peers:
        raise ConfigError("dds.peers: with dds.multicast=false discovery needs at least one peer address")
    peers = "".join(f'<Peer address="{peer}"/>' for peer in cfg.peers)
    return (
        "<CycloneDDS><Domain id='any'><General>"
        f'<Interfaces><NetworkInterface name="{cfg.interface}"/></Interfaces>'
        f"<AllowMulticast>{'true' if cfg.multicast else 'false'}</AllowMulticast></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>"
        f"<Peers>{peers}</Peers></Discovery></Domain></CycloneDDS>"
    )


def topic_name(cfg: DdsConfig, name: str) -> str:
    """The DDS name of ROS topic ``name`` in the robot's namespace."""
    if not _NAMESPACE.fullmatch(cfg.namespace):
        raise ConfigError(f"dds.namespace: '{cfg.namespace}' is not a ROS namespace (expected e.g. tb3_0)")
    namespace = cfg.namespace.strip("/")
    return f"rt/{namespace}/{name}" if namespace else f"rt/{name}"


def _qos(reliable: bool, depth: int) -> Any:
    reliability = Policy.Reliability.Reliable(duration(seconds=1)) if reliable else Policy.Reliability.BestEffort
    return Qos(
        reliability,
        Policy.History.KeepLast(depth),
        Policy.Durability.Volatile,
        Policy.DataRepresentation(use_cdrv0_representation=True),  # XCDR1, as ROS 2
    )


SENSOR_QOS = {"reliable": False, "depth": 5}  # rclcpp's SensorDataQoS: the LDS driver's scan
DEFAULT_QOS = {"reliable": True, "depth": 10}  # rclcpp's default: odom, cmd_vel, goal_pose


class Participant:
    """One DDS participant on the configured network; readers and writers by ROS topic name."""

    def __init__(self, cfg: DdsConfig) -> None:
        require_cyclonedds()
        os.environ.setdefault("CYCLONEDDS_URI", network_uri(cfg))  # read when the domain starts; a user's wins
        self.cfg = cfg
        self.participant = DomainParticipant(cfg.domain_id)
        self.topics: dict[str, Any] = {}

    def _topic(self, name: str, message_type: type) -> Any:
        if name not in self.topics:
            self.topics[name] = Topic(self.participant, topic_name(self.cfg, name), message_type)
        return self.topics[name]

    def reader(self, name: str, message_type: type, reliable: bool = False, depth: int = 10) -> Any:
        """Best effort by default: it matches reliable and best-effort writers alike."""
        return DataReader(self.participant, self._topic(name, message_type), qos=_qos(reliable, depth))

    def writer(self, name: str, message_type: type, reliable: bool = True, depth: int = 10) -> Any:
        """Reliable by default: a reliable reader (the robot's cmd_vel) matches only reliable writers."""
        return DataWriter(self.participant, self._topic(name, message_type), qos=_qos(reliable, depth))


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM (a cluster's, ``kill``'s) ends a node as Ctrl-C does: through its ``finally``, which stops the robot."""

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def take(reader: Any) -> list[Any]:
    """The samples a reader holds, taken; not the notices of a writer that went away (no data in them)."""
    return [sample for sample in reader.take(N=64) if not isinstance(sample, InvalidSample)]
