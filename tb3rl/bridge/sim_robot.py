"""A simulated TurtleBot3 Burger on the ROS 2 wire: any world of ours as the robot would publish it.

``scan`` at LDS-01 conventions (360 rays at 1 degree from 0, 0.12-3.5 m, 0.0 for no return and for the blind
zone, Gaussian noise), ``odom`` (``base_footprint`` in ``odom``, here the world's frame, so the worlds' test
goals are goals as they are) and ``clock``, one control period of the torch simulator per step, moved by the
last ``cmd_vel`` (clipped to the Burger's 0.22 m/s and 2.84 rad/s). ``real_time_factor`` paces the steps on
the wall clock; 0 runs in lockstep instead: after each scan it waits for the drive's command (as fast as
both can go, on the published ``clock``, as ROS's ``use_sim_time``).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import torch

from tb3rl import robot
from tb3rl.bridge.dds import sigterm_as_interrupt, take
from tb3rl.files import write_text_atomic

MAX_LINEAR = 0.22  # m/s, TurtleBot3 Burger
MAX_ANGULAR = 2.84  # rad/s
LDS_RAYS = 360


class SimulatedBurger:
    """One robot in one world: the torch simulator's kinematics and rays, LDS-01 scans."""

    def __init__(self, world: Any, pose: tuple[float, float, float], noise_std: float, seed: int) -> None:
        from tb3rl.sim.base import SimParams
        from tb3rl.sim.torch_sim import TorchSimulator

        self.sim = TorchSimulator(world, 1, SimParams(), "cpu", dtype=torch.float64)
        self.sim.reset(torch.tensor([0]), torch.tensor([pose], dtype=torch.float64))
        self.angles = torch.arange(LDS_RAYS, dtype=torch.float64) * (2 * math.pi / LDS_RAYS)
        self.noise_std = noise_std
        self.seed = seed
        self.generator = torch.Generator().manual_seed(seed * 1_000_003)
        self.time = 0.0
        self.command = (0.0, 0.0)
        self.touched = False
        self.placements: list[dict[str, Any]] = [{"time": 0.0, "pose": list(pose), "touched": False}]
        self.last_placement: tuple[int, int] | None = None
        self._scan: tuple[tuple[float, int], list[float]] | None = None  # (time, placement): that period's scan

    def place(self, pose: tuple[float, float, float]) -> None:
        """Put the robot at ``pose``, wheels at rest (``initialpose``): a new placement, a new contact record."""
        self.sim.reset(torch.tensor([0]), torch.tensor([pose], dtype=torch.float64))
        self.command = (0.0, 0.0)
        self.placements.append({"time": self.time, "pose": list(pose), "touched": False})
        # each placement's noise from its own stream: a trial does not depend on how long the one before took
        self.generator.manual_seed(self.seed * 1_000_003 + len(self.placements))

    @property
    def increment(self) -> float:
        return 2 * math.pi / LDS_RAYS

    def pose(self) -> tuple[float, float, float]:
        x, y, yaw = self.sim.poses()[0].tolist()
        return x, y, yaw

    def scan(self) -> list[float]:
        """LDS-01 ranges: noisy, 0.0 where there is no return or the obstacle is inside the blind zone. One
        scan a period and placement: a lockstep robot republishes its first period until the drive answers,
        as often as discovery takes, and that must not move the noise stream."""
        key = (self.time, len(self.placements))
        if self._scan is None or self._scan[0] != key:
            self._scan = (key, self._fresh_scan())
        return self._scan[1]

    def _fresh_scan(self) -> list[float]:
        ranges = self.sim.scan_at(self.angles)[0]
        if self.noise_std > 0:
            ranges = ranges + self.noise_std * torch.randn(LDS_RAYS, generator=self.generator, dtype=torch.float64)
        valid = torch.isfinite(ranges) & (ranges >= robot.LIDAR_RANGE_MIN) & (ranges <= robot.LIDAR_RANGE_MAX)
        return torch.where(valid, ranges, 0.0).to(torch.float32).tolist()

    def step(self) -> bool:
        """One control period under the last command; whether the body touched anything."""
        linear = min(max(self.command[0], -MAX_LINEAR), MAX_LINEAR)
        angular = min(max(self.command[1], -MAX_ANGULAR), MAX_ANGULAR)
        touched = bool(self.sim.step(torch.tensor([linear], dtype=torch.float64), torch.tensor([angular]))[0])
        self.touched |= touched
        self.placements[-1]["touched"] |= touched
        self.time += self.sim.params.control_dt
        return touched


def scan_message(burger: SimulatedBurger) -> Any:
    from tb3rl.bridge.messages import Header, LaserScan, stamp

    increment = burger.increment
    return LaserScan(
        header=Header(stamp=stamp(burger.time), frame_id="base_scan"),
        angle_min=0.0,
        angle_max=2 * math.pi - increment,
        angle_increment=increment,
        time_increment=robot.CONTROL_DT / LDS_RAYS,
        scan_time=robot.CONTROL_DT,
        range_min=robot.LIDAR_RANGE_MIN,
        range_max=robot.LIDAR_RANGE_MAX,
        ranges=burger.scan(),
    )


def odom_message(burger: SimulatedBurger) -> Any:
    from tb3rl.bridge.messages import (
        Header,
        Odometry,
        Point,
        Pose,
        PoseWithCovariance,
        Twist,
        TwistWithCovariance,
        Vector3,
        stamp,
        yaw_orientation,
    )

    x, y, yaw = burger.pose()
    orientation = yaw_orientation(yaw)
    twist = Twist(linear=Vector3(x=burger.command[0]), angular=Vector3(z=burger.command[1]))
    return Odometry(
        header=Header(stamp=stamp(burger.time), frame_id="odom"),
        child_frame_id="base_footprint",
        pose=PoseWithCovariance(pose=Pose(position=Point(x=x, y=y), orientation=orientation)),
        twist=TwistWithCovariance(twist=twist),
    )


def command_of(message: Any) -> tuple[float, float]:
    """(linear x, angular z) of a Twist or TwistStamped, anything non-finite as a stop."""
    twist = getattr(message, "twist", message)
    linear, angular = float(twist.linear.x), float(twist.angular.z)
    return (linear, angular) if math.isfinite(linear) and math.isfinite(angular) else (0.0, 0.0)


def run_sim_robot(cfg: Any, world: Any, out_dir: Path) -> dict[str, Any]:
    """Publish and move until ``max_seconds`` of simulated time (or Ctrl-C); the robot's last state. Each
    placement's body contact goes to ``contacts.json`` (what the drive's readings cannot tell)."""
    from tb3rl.bridge.dds import SENSOR_QOS, Participant
    from tb3rl.bridge.messages import Clock, LaserScan, Odometry, PoseWithCovarianceStamped, Twist, TwistStamped

    start = _start_pose(cfg, world)
    burger = SimulatedBurger(world, start, cfg.lidar_noise_std, cfg.seed)
    node = Participant(cfg.dds)
    scans = node.writer("scan", LaserScan, **SENSOR_QOS)
    odoms = node.writer("odom", Odometry)
    clock = node.writer("clock", Clock, reliable=False, depth=1)
    commands = node.reader("cmd_vel", TwistStamped if cfg.cmd_vel == "twist_stamped" else Twist)
    placements = node.reader("initialpose", PoseWithCovarianceStamped, reliable=True)
    placed = node.writer(PLACED_TOPIC, PoseWithCovarianceStamped)
    wall_start, driven = time.monotonic(), False
    with sigterm_as_interrupt():
        try:
            while cfg.max_seconds is None or burger.time < cfg.max_seconds:
                writers = (clock, odoms, scans, placed)
                driven = _one_period(cfg, burger, writers, commands, placements, wall_start, driven)
        finally:
            write_text_atomic(out_dir / "contacts.json", json.dumps(burger.placements, indent=1))
    x, y, yaw = burger.pose()
    return {"time": burger.time, "pose": [x, y, yaw], "touched": burger.touched}


def _start_pose(cfg: Any, world: Any) -> tuple[float, float, float]:
    """``pose`` (three finite numbers inside the arena) or the world's start; ``cmd_vel`` a known type."""
    from tb3rl.bridge.config import check_cmd_vel
    from tb3rl.errors import ConfigError

    check_cmd_vel(cfg.cmd_vel)
    if cfg.pose is None:
        return world.start.x, world.start.y, world.start.yaw
    pose = list(cfg.pose)
    if len(pose) != 3 or not all(isinstance(v, int | float) and math.isfinite(v) for v in pose):
        raise ConfigError("pose: expected [x, y, yaw] of three finite numbers (metres, radians)")
    if not world.arena.contains((pose[0], pose[1])):
        raise ConfigError(f"pose: [{pose[0]:g}, {pose[1]:g}] is outside the arena {world.arena}")
    return float(pose[0]), float(pose[1]), float(pose[2])


def _one_period(
    cfg: Any, burger: SimulatedBurger, writers: tuple, commands: Any, placements: Any, wall_start: float, driven: bool
) -> bool:
    """Take a new placement, publish, take the command, step: one control period. Whether the drive has
    spoken yet (lockstep: time starts with its first command, once discovery is done)."""
    from tb3rl.bridge.messages import Clock, stamp

    clock, odoms, scans, placed = writers
    for message in take(placements):
        pose, stamp_of = placement_of(message), (message.header.stamp.sec, message.header.stamp.nanosec)
        if pose is not None and stamp_of != burger.last_placement:  # a repeated initialpose is the same one
            burger.place(pose)
            burger.last_placement = stamp_of
            message.header.stamp = stamp(burger.time)  # when it took effect: the period published next
            placed.write(message)
    clock.write(Clock(clock=stamp(burger.time)))
    odoms.write(odom_message(burger))
    scans.write(scan_message(burger))
    received = _wait_for_command(commands, cfg) if cfg.real_time_factor == 0 else take(commands)
    if received:
        burger.command, driven = command_of(received[-1]), True
    elif cfg.real_time_factor == 0 and not driven:
        return driven
    if cfg.real_time_factor > 0:
        lag = wall_start + (burger.time + robot.CONTROL_DT) / cfg.real_time_factor - time.monotonic()
        time.sleep(max(lag, 0.0))
    burger.step()
    return driven


PLACED_TOPIC = "tb3rl/placed"  # the simulated robot's echo of an initialpose, stamped with the period it took effect


def placement_of(message: Any) -> tuple[float, float, float] | None:
    """An ``initialpose``'s (x, y, yaw), or None where it is not a pose (not finite, no orientation)."""
    from tb3rl.bridge.core import MalformedMessage, Odom

    try:
        pose = Odom.from_pose(message.pose.pose)
    except MalformedMessage:
        return None
    return pose.x, pose.y, pose.yaw


def _wait_for_command(reader: Any, cfg: Any) -> list[Any]:
    """Lockstep: the drive's answer to the scan just published, or nothing after the timeout (the robot
    then keeps its last command, as a real one does)."""
    deadline = time.monotonic() + cfg.lockstep_timeout_s
    while time.monotonic() < deadline:
        received = take(reader)
        if received:
            return received
        time.sleep(0.0005)
    return []
