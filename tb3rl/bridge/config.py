"""The bridge programs' schemas (Hydra): tb3rl-drive, tb3rl-replay, tb3rl-sim-robot, and where DDS goes.

Kept apart from the modules that use them, so that composing a config loads neither torch nor cyclonedds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from tb3rl import robot
from tb3rl.errors import ConfigError
from tb3rl.ranges import MAX_SEED, bounded

CMD_VEL_TYPES = ("twist", "twist_stamped")
DISTROS = ("humble", "jazzy")


def check_cmd_vel(value: str) -> None:
    """The command's message type, for the drive and the simulated robot alike."""
    if value not in CMD_VEL_TYPES:
        raise ConfigError(f"cmd_vel: unknown '{value}' (expected one of {list(CMD_VEL_TYPES)})")


@dataclass
class DdsConfig:
    """Where the bridge's DDS traffic goes (``dds.*`` of tb3rl-drive and tb3rl-sim-robot)."""

    domain_id: int = bounded(0, 0, 232)  # ROS_DOMAIN_ID of the robot
    namespace: str = ""  # the robot's ROS namespace (e.g. tb3_0): topics rt/<namespace>/scan ...
    interface: str = "lo"  # the network interface (wlan0, eth0 ...); lo keeps every packet on this machine
    multicast: bool = False  # ROS 2's default discovery on a real network; off on loopback
    peers: list[str] = field(default_factory=lambda: ["127.0.0.1"])  # unicast discovery addresses


@dataclass
class DriveConfig:
    """``tb3rl-drive checkpoint=<run>/checkpoint.pt goal=[x,y]`` (conf/drive.yaml)."""

    checkpoint: str | None = None  # a training run's checkpoint.pt
    export: str | None = None  # or an export folder with policy.onnx and policy.json
    goal: list[float] | None = None  # [x, y] in the odom frame; None: wait for goal_pose
    cmd_vel: str = "twist"  # twist (Humble) | twist_stamped (Jazzy)
    use_sim_time: bool = False  # follow the published clock (tb3rl-sim-robot, Gazebo) instead of the wall clock
    stale_after_s: float | None = bounded(None, 0.0, 60.0, low_open=True)  # None: 1.5 control periods (Driver)
    exit_when_done: bool = False  # exit once the goal is reached or a collision reading stopped the robot
    max_seconds: float | None = bounded(None, 0.0, 10**7, low_open=True)  # of the followed clock, then stop
    # the test protocol over the wire instead of one goal: a world's test goals, each trials_per_goal times from
    # its start pose (put there through initialpose: tb3rl-sim-robot), max_steps policy steps a trial
    protocol: str | None = None  # a world name or file (world=... of the simulated robot)
    trials_per_goal: int = bounded(25, 1, 10_000)
    max_steps: int = bounded(500, 1, 10**6)
    record: bool = True  # an MCAP of the drive in <out_dir>/bag
    distro: str = "humble"  # message definitions in the recording: humble | jazzy
    out_dir: str | None = None  # None uses Hydra's output directory (outputs/drives/...)
    dds: DdsConfig = field(default_factory=DdsConfig)


@dataclass
class ReplayConfig:
    """``tb3rl-replay bag=<rosbag2 folder> checkpoint=...`` (conf/replay.yaml)."""

    bag: str | None = None  # a rosbag2 folder (a drive's <out_dir>/bag, or ros2 bag record's)
    checkpoint: str | None = None
    export: str | None = None
    goal: list[float] | None = None  # [x, y] in odom; None: the bag's goal_pose messages
    distro: str = "humble"
    out_dir: str | None = None


@dataclass
class SimRobotConfig:
    """``tb3rl-sim-robot world=first``: the simulated robot's settings (conf/sim_robot.yaml)."""

    world: Any = None  # from the world group (world=first), or a world file
    pose: list[float] | None = None  # x, y, yaw (rad) at the start; None: the world's start pose
    lidar_noise_std: float = bounded(robot.LIDAR_NOISE_STD, 0.0, 1.0)  # m, Gazebo's LDS model
    real_time_factor: float = bounded(1.0, 0.0, 100.0)  # 1 real time, 2 twice as fast; 0 lockstep with the drive
    lockstep_timeout_s: float = bounded(2.0, 0.01, 60.0)  # wall seconds to wait for a command in lockstep
    max_seconds: float | None = bounded(None, 0.0, 10**7, low_open=True)  # simulated seconds, then exit
    cmd_vel: str = "twist"  # twist (Humble) | twist_stamped (Jazzy)
    seed: int = bounded(0, 0, MAX_SEED)
    out_dir: str | None = None  # None uses Hydra's output directory (contacts.json: body contact per placement)
    dds: DdsConfig = field(default_factory=DdsConfig)
