"""The robot side of a trained policy, with no transport: sensor data in, one velocity command out,
exactly as the policy was trained (tb3rl.envs.task builds the same observation in simulation).

* **Beams by angle.** Each of the policy's beams takes the ray of the scan nearest its training angle
  (``angle_min + k * angle_increment``, any count, any first angle, either direction). Nearest rather than
  the minimum over a sector: training cast one ray per beam, and a sector minimum reads systematically
  shorter than anything the policy saw. At LDS-01's 1 degree the chosen ray is within half a degree.
* **Sensor conventions.** A ray is a reading (finite, within the message's ``[range_min, range_max]``),
  *far* (``+inf`` or above ``range_max``: no return), *near* (``-inf`` or below ``range_min`` but above 0,
  REP 117's "too close"), *empty* (NaN: LDS-02's empty bin, no data at all) or *zero* (LDS-01's 0.0: no return
  **or** too close, which the driver cannot tell apart). Readings get the training's substitutes (above the
  training range -> ``beyond_range_value``, below it -> ``below_range_value``), far rays the beyond value,
  near rays the below value. An empty ray is skipped for the next nearest ray within half a beam spacing;
  a beam with no ray left there reads beyond range (an empty bin is never a collision reading, unlike the
  authors' Gazebo NaN -> 0.1 rule). A zero ray reads beyond range unless a reading within
  ``ZERO_GUARD_RAYS`` rays of it is closer than ``ZERO_GUARD_M``: an obstacle inside the LDS-01's 0.12 m
  blind zone is nearly touching the body and spans tens of degrees, so its edges show as close readings
  beside the zeros, while a true no-return ray sits among far readings. Safe in the sense that a zero is
  taken as "too close" (a collision reading, the robot stops) whenever anything near is seen beside it.
* **Frames.** The scan is in ``base_scan``, ``LIDAR_MOUNT_OFFSET`` m along the heading from ``base_footprint``
  (behind it), as the simulator casts its rays; odometry gives ``base_footprint`` in ``odom`` and goals are
  points in ``odom`` (no TF: the policy needs the goal relative to the robot, from the same odometry).
* **Stops** (a zero command): no goal yet, no fresh scan or odometry (older than ``stale_after_s``), the goal
  reached (distance below the goal radius), a collision reading (any beam below the collision distance, as
  the task ends an episode, or any ray of the scan hitting the body: the robot's stand-in for the
  simulator's contact), a malformed message, a non-finite observation, and shutdown.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tb3rl import robot
from tb3rl.errors import UserInputError
from tb3rl.history import History

ZERO_GUARD_RAYS = 3  # rays on each side of a 0.0 that are looked at
ZERO_GUARD_M = 0.25  # m: a reading this close beside a 0.0 makes the 0.0 "too close"
MAX_GOAL_M = 1000.0  # m from the odometry origin: a goal farther away is a mistake, not a goal


class MalformedMessage(UserInputError):
    """A message the bridge cannot use (named, never quoted); the robot stops until a good one arrives."""


@dataclass(frozen=True)
class Contract:
    """What the policy was trained with (``policy.json`` of an export, or a checkpoint's config)."""

    beam_angles: tuple[float, ...]
    range_min: float
    range_max: float
    beyond_range_value: float
    below_range_value: float
    distance_decimals: int | None
    linear_velocity: float
    angular_velocities: tuple[float, ...]
    control_dt: float
    goal_radius: float
    collision_distance: float
    lidar_mount_offset: float = robot.LIDAR_MOUNT_OFFSET
    history: History = field(default_factory=History)  # how the policy's input is built from frames (tb3rl.history)
    # an actor-critic's policy (env.actions=continuous) gives the angular command itself, within these bounds
    # (rad/s); None: it gives an index into angular_velocities
    angular_range: tuple[float, float] | None = None
    # env.actions=twist: the command is [linear, angular], its linear velocity within these bounds (m/s)
    linear_range: tuple[float, float] | None = None

    @classmethod
    def from_env(cls, config: Any) -> Contract:
        """From a task's settings (tb3rl.envs.config.EnvConfig), with the paper's 24 beams."""
        return cls(
            tuple(robot.beam_angles()), config.lidar_range_min, config.lidar_range_max,
            config.lidar_beyond_range_value, config.lidar_below_range_value, config.distance_decimals,
            config.linear_velocity, tuple(config.angular_velocities), config.control_dt, config.goal_radius,
            config.collision_distance, history=config.history,
            angular_range=config.angular_range if config.continuous else None,
            linear_range=config.linear_range if config.twist else None,
        )  # fmt: skip

    @classmethod
    def from_metadata(cls, meta: Mapping[str, Any]) -> Contract:
        """From an export's ``policy.json`` (tb3rl.export.metadata)."""
        obs, actions, thresholds = meta["observation"], meta["actions"], meta["thresholds"]
        low, high = obs["lidar_range"]
        kind = actions.get("kind", "discrete")  # before format_version 4: discrete
        continuous = kind in ("continuous", "twist")
        return cls(
            beam_angles=tuple(float(a) for a in obs["ranges"]["beam_angles_rad"]),
            range_min=float(low),
            range_max=float(high),
            beyond_range_value=float(high if obs["beyond_range_value"] is None else obs["beyond_range_value"]),
            below_range_value=float(low if obs["below_range_value"] is None else obs["below_range_value"]),
            distance_decimals=obs["distance"]["decimals"],
            linear_velocity=float(actions["linear_velocity_m_s"]),
            angular_velocities=() if continuous else tuple(float(v) for v in actions["angular_velocities_rad_s"]),
            angular_range=_bounds(actions, "angular_range_rad_s") if continuous else None,
            linear_range=_bounds(actions, "linear_range_m_s") if kind == "twist" else None,
            control_dt=float(actions["control_dt_s"]),
            goal_radius=float(thresholds["goal_radius_m"]),
            collision_distance=float(thresholds["collision_distance_m"]),
            lidar_mount_offset=float(meta.get("frames", {}).get("lidar_mount_offset_m", robot.LIDAR_MOUNT_OFFSET)),
            # format_version 2 has no history: one frame
            history=History.from_description(
                meta.get("history", History().describe()), meta["inputs"]["observation"][1]
            ),
        )


def _bounds(actions: Mapping[str, Any], key: str) -> tuple[float, float]:
    """policy.json's continuous command bounds: two finite numbers, low below high."""
    low, high = (float(b) for b in actions[key])
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"{key}: expected two finite numbers, low below high")
    return low, high


@dataclass(frozen=True)
class Scan:
    """A LaserScan's geometry and ranges, whatever carried it."""

    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: np.ndarray  # float32 [count]

    def check(self) -> None:
        """One line naming what is wrong; nothing quoted from the message beyond its sizes."""
        count = len(self.ranges)
        if count == 0 or count > 100_000:
            raise MalformedMessage(f"scan: {count} ranges (expected 1 to 100000)")
        numbers = (self.angle_min, self.angle_increment, self.range_min, self.range_max)
        if not all(math.isfinite(v) for v in numbers):
            raise MalformedMessage("scan: angle_min, angle_increment, range_min and range_max must be finite")
        if self.angle_increment == 0 or count * abs(self.angle_increment) > 2 * math.pi * (1 + 1e-3):
            raise MalformedMessage(f"scan: {count} rays of the given increment do not fit one turn")
        if not 0 <= self.range_min < self.range_max:
            raise MalformedMessage("scan: expected 0 <= range_min < range_max")


def _nearest_rays(scan: Scan, angles: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """[beams, count] ray indices by angular distance to each beam angle, and those distances."""
    ray_angles = scan.angle_min + scan.angle_increment * np.arange(len(scan.ranges))
    gap = np.abs(np.angle(np.exp(1j * (ray_angles[None, :] - np.asarray(angles)[:, None]))))
    order = np.argsort(gap, axis=1, kind="stable")
    return order, np.take_along_axis(gap, order, axis=1)


def _classes(scan: Scan) -> tuple[np.ndarray, ...]:
    """Each ray's kind (module doc): reading, far, near, zero (NaN is none of them: empty)."""
    ranges = np.asarray(scan.ranges, dtype=np.float64)
    reading = np.isfinite(ranges) & (ranges >= scan.range_min) & (ranges <= scan.range_max) & (ranges > 0)
    far = (ranges == np.inf) | (np.isfinite(ranges) & (ranges > scan.range_max))
    near = (ranges == -np.inf) | (np.isfinite(ranges) & (ranges > 0) & (ranges < scan.range_min))
    return ranges, reading, far, near, ranges == 0


def contact_anywhere(scan: Scan, contract: Contract) -> bool:
    """Any ray of the whole scan, not only the policy's beams, whose hit point lies on the robot's body
    (``BODY_RADIUS`` of the centre): the robot's stand-in for the simulator's contact, which ends a training
    episode wherever between the beams the obstacle is. A ray too close to measure (``-inf``) counts at the
    lidar; a 0.0 tells no distance and counts only through the beams, as in training."""
    ranges, reading, _, near, _ = _classes(scan)
    known = reading | near
    distance = np.where(np.isfinite(ranges), np.abs(ranges), 0.0)[known]
    angles = (scan.angle_min + scan.angle_increment * np.arange(len(ranges)))[known]
    x = contract.lidar_mount_offset + distance * np.cos(angles)
    return bool((np.hypot(x, distance * np.sin(angles)) < robot.BODY_RADIUS).any())


def scan_to_beams(scan: Scan, contract: Contract) -> np.ndarray:
    """The policy's range readings [beams] from a scan of any layout and sensor convention (module doc)."""
    scan.check()
    ranges, reading, far, near, zero = _classes(scan)
    value = np.where(ranges > contract.range_max, contract.beyond_range_value, ranges)
    value = np.where(value < contract.range_min, contract.below_range_value, value)
    order, gap = _nearest_rays(scan, contract.beam_angles)
    half_spacing = math.pi / max(len(contract.beam_angles) - 1, 1)
    beams = np.full(len(contract.beam_angles), contract.beyond_range_value)
    for beam, (rays, gaps) in enumerate(zip(order, gap, strict=True)):
        for ray, distance in zip(rays, gaps, strict=True):
            if distance > half_spacing and ray != rays[0]:
                break  # only empty rays within half a beam spacing: no return seen, beyond range
            if reading[ray]:
                beams[beam] = value[ray]
            elif near[ray] or (zero[ray] and _close_beside(ranges, reading, ray)):
                beams[beam] = contract.below_range_value
            elif not (far[ray] or zero[ray]):
                continue  # empty (NaN): the next nearest ray
            break
    return beams.astype(np.float32)


def _close_beside(ranges: np.ndarray, reading: np.ndarray, ray: int) -> bool:
    """A reading closer than ZERO_GUARD_M within ZERO_GUARD_RAYS rays of ``ray`` (the scan wraps around)."""
    around = [(ray + k) % len(ranges) for k in range(-ZERO_GUARD_RAYS, ZERO_GUARD_RAYS + 1) if k]
    return any(reading[i] and ranges[i] < ZERO_GUARD_M for i in around)


@dataclass(frozen=True)
class Odom:
    """``base_footprint`` in ``odom``: position and yaw (from the quaternion)."""

    x: float
    y: float
    yaw: float

    @classmethod
    def from_pose(cls, pose: Any) -> Odom:
        """A ``geometry_msgs/Pose`` (ours or rosbags'): odometry's and ``initialpose``'s."""
        p, q = pose.position, pose.orientation
        return cls.from_quaternion(p.x, p.y, q.x, q.y, q.z, q.w)

    @classmethod
    def from_quaternion(cls, x: float, y: float, qx: float, qy: float, qz: float, qw: float) -> Odom:
        values = (x, y, qx, qy, qz, qw)
        if not all(math.isfinite(v) for v in values) or qx * qx + qy * qy + qz * qz + qw * qw < 1e-12:
            raise MalformedMessage("odom: expected a finite position and a non-zero finite orientation")
        return cls(x, y, math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz)))


def check_goal(goal: Sequence[float]) -> tuple[float, float]:
    """A goal point in ``odom``: two finite numbers within MAX_GOAL_M of the origin."""
    if (
        not isinstance(goal, Sequence)
        or len(goal) != 2
        or not all(isinstance(v, int | float) and math.isfinite(v) for v in goal)
    ):
        raise MalformedMessage("goal: expected two finite numbers [x, y] in metres in the odom frame")
    if max(abs(goal[0]), abs(goal[1])) > MAX_GOAL_M:
        raise MalformedMessage(f"goal: more than {MAX_GOAL_M:g} m from the odometry origin")
    return float(goal[0]), float(goal[1])


def goal_observation(odom: Odom, goal: tuple[float, float], contract: Contract) -> tuple[float, float]:
    """Heading to the goal in [-pi, pi] and distance to it, as the task computes them (float32, rounded)."""
    dx, dy = np.float32(goal[0] - odom.x), np.float32(goal[1] - odom.y)
    heading = np.float32(math.atan2(dy, dx) - np.float32(odom.yaw))
    heading = np.float32((heading + math.pi) % (2 * math.pi) - math.pi)
    distance = np.float32(math.hypot(dx, dy))
    if contract.distance_decimals is not None:
        distance = np.float32(round(float(distance), contract.distance_decimals))
    return float(heading), float(distance)


@dataclass(frozen=True)
class Command:
    """A velocity command and why it was given; observation and Q-values where the policy ran."""

    linear: float
    angular: float
    reason: str  # "policy", or why the robot stands still
    observation: np.ndarray | None = None
    q_values: np.ndarray | None = None
    action: int | None = None

    @property
    def is_stop(self) -> bool:
        return self.linear == 0.0 and self.angular == 0.0


# observation [inputs] -> (Q-values, greedy action, or tb3rl.export.STOP_ACTION where the input is invalid);
# with Contract.angular_range, (the command array, its angular command in rad/s, or NaN where the input is
# invalid)
Policy = Callable[[np.ndarray], tuple[np.ndarray, float]]


@dataclass
class Driver:
    """The bridge's state machine: the latest scan and odometry, the goal, and the step that turns them
    into a command at the policy's control period. Times are seconds of whichever clock the node follows."""

    policy: Policy
    contract: Contract
    stale_after_s: float | None = None  # default: 1.5 control periods (a scan's jitter, not a missed scan)
    # on a simulated clock: step once odometry as new as the scan is in (in lockstep a step's scan and
    # odometry carry one stamp and arrive in either order, so without the wait a loaded machine steps on
    # the older odometry, and a replay of the bag would not see what the drive saw); no watchdog stop
    # before the first of both
    simulated_clock: bool = False
    scan: np.ndarray | None = None
    scan_touches: bool = False
    scan_time: float = -math.inf
    odom: Odom | None = None
    odom_time: float = -math.inf
    goal: tuple[float, float] | None = None
    status: str = "no goal"
    last_step_time: float = -math.inf
    log: list[str] = field(default_factory=list)
    # the last policy input of this drive to the goal: its history (None: the next step starts one, as an episode)
    previous: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.stale_after_s is None:
            self.stale_after_s = 1.5 * self.contract.control_dt
        self.last_watchdog_time = -math.inf

    def set_goal(self, goal: Sequence[float]) -> None:
        self.goal = check_goal(goal)
        self.status = "driving"
        self.previous = None  # a new goal is a new episode

    def on_scan(self, scan: Scan, now: float) -> None:
        """A scan taken at ``now``; one older than the scan in hand (overtaken on the wire) is dropped."""
        if now < self.scan_time:
            return
        self.scan, self.scan_time = scan_to_beams(scan, self.contract), now
        self.scan_touches = contact_anywhere(scan, self.contract)

    def on_odom(self, odom: Odom, now: float) -> None:
        if now >= self.odom_time:  # likewise
            self.odom, self.odom_time = odom, now

    def due(self, now: float) -> bool:
        """A fresh scan since the last step, and a control period gone (a faster sensor is not stepped faster):
        the policy acts once per scan, as in training, never twice on the same one."""
        fresh = self.scan_time > self.last_step_time and now - self.last_step_time >= 0.9 * self.contract.control_dt
        return fresh and (not self.simulated_clock or self.odom_time >= self.scan_time)

    def watchdog(self, now: float) -> Command | None:
        """Between steps: a stop once the scan or odometry is stale (repeated every control period), else
        nothing (the robot keeps the last command until the next scan)."""
        if self.status != "driving" or now - self.last_watchdog_time < self.contract.control_dt:
            return None
        if self.simulated_clock and (self.scan is None or self.odom is None):
            # simulated time stands until the robot has spoken: a stop before its first scan would be taken
            # by a lockstep robot as the answer to a period the policy has not seen
            return None
        for name, seen in (("scan", self.scan_time), ("odometry", self.odom_time)):
            if now - seen > self.stale_after_s:
                self.last_watchdog_time = now
                return self.stop(f"stale {name}")
        return None

    def stop(self, reason: str) -> Command:
        """Stand still; the history starts again (training saw no gaps between steps)."""
        self.previous = None
        return Command(0.0, 0.0, reason)

    def step(self, now: float) -> Command:
        """The command for ``now``: the policy's, or a stop with its reason."""
        self.last_step_time = now
        if self.goal is None or self.status != "driving":
            return self.stop(self.status)
        if self.scan is None or now - self.scan_time > self.stale_after_s:
            return self.stop("stale scan")
        if self.odom is None or now - self.odom_time > self.stale_after_s:
            return self.stop("stale odometry")  # odometry at 20 Hz on the robot, with each scan in the simulator
        heading, distance = goal_observation(self.odom, self.goal, self.contract)
        frame = np.concatenate((self.scan, np.float32([heading, distance]))).astype(np.float32)
        if not np.isfinite(frame).all():
            return self.stop("non-finite observation")
        history = self.contract.history
        observation = history.first(frame) if self.previous is None else history.next(self.previous, frame)
        self.previous = observation
        if (self.scan < self.contract.collision_distance).any() or self.scan_touches:  # first, as the task
            self.status = "collision reading"
            return Command(0.0, 0.0, self.status, observation)
        if distance < self.contract.goal_radius:
            self.status = "goal reached"
            return Command(0.0, 0.0, self.status, observation)
        outputs, action = self.policy(observation)
        if self.contract.angular_range is not None:
            return self._command(outputs, action, observation)
        q_values = outputs
        if not 0 <= action < len(self.contract.angular_velocities):  # the policy's STOP_ACTION: an invalid row
            return Command(0.0, 0.0, "policy found its input invalid", observation, q_values, action)
        angular = self.contract.angular_velocities[action]
        return Command(self.contract.linear_velocity, angular, "policy", observation, q_values, action)

    def _command(self, outputs: np.ndarray, angular: float, observation: np.ndarray) -> Command:
        """A continuous policy's command, kept within the contract's bounds (as the task clips it); NaN: a stop.
        A twist's linear velocity is its command's first column; otherwise the contract's fixed one."""
        if not math.isfinite(angular):
            return Command(0.0, 0.0, "policy found its input invalid", observation)
        low, high = self.contract.angular_range
        linear = self.contract.linear_velocity
        if self.contract.linear_range is not None:
            slowest, fastest = self.contract.linear_range
            linear = min(max(float(outputs[0]), slowest), fastest)
        return Command(linear, min(max(angular, low), high), "policy", observation)
