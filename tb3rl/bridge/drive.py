"""``tb3rl-drive``: a trained policy driving a TurtleBot3 (real, Gazebo's, or tb3rl-sim-robot) over ROS 2,
and ``tb3rl-replay``: the same policy run open loop over a recorded bag.

The node reads ``scan`` (best effort, as the LDS driver publishes), ``odom`` and ``goal_pose`` (RViz's
"2D Goal Pose") and writes ``cmd_vel`` (Twist for Humble, TwistStamped for Jazzy). Every decision is
tb3rl.bridge.core's; this module only moves messages and keeps time (the wall clock, or the published
``clock`` with ``use_sim_time=true``).
"""

from __future__ import annotations

import csv
import json
import logging
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from tb3rl.bridge.config import DISTROS, check_cmd_vel
from tb3rl.bridge.core import Command, Contract, Driver, MalformedMessage, Odom, Policy, Scan
from tb3rl.bridge.dds import sigterm_as_interrupt, take
from tb3rl.errors import ConfigError

log = logging.getLogger("tb3rl.drive")


def load_policy(cfg: Any) -> tuple[Policy, Contract]:
    """``checkpoint`` or ``export``, exactly one."""
    from tb3rl.bridge.policy import policy_from_checkpoint, policy_from_export

    if (cfg.checkpoint is None) == (cfg.export is None):
        raise ConfigError("checkpoint, export: give one (a run's checkpoint.pt, or an ONNX export folder)")
    if cfg.checkpoint is not None:
        return policy_from_checkpoint(Path(cfg.checkpoint))
    return policy_from_export(Path(cfg.export))


def scan_of(message: Any) -> Scan:
    """A LaserScan (ours or rosbags') as the core's Scan."""
    ranges = np.asarray(message.ranges, dtype=np.float32)
    return Scan(
        float(message.angle_min),
        float(message.angle_increment),
        float(message.range_min),
        float(message.range_max),
        ranges,
    )


def odom_of(message: Any) -> Odom:
    return Odom.from_pose(message.pose.pose)


def goal_of(message: Any) -> list[float]:
    return [float(message.pose.position.x), float(message.pose.position.y)]


def check_drive_config(cfg: Any) -> None:
    check_cmd_vel(cfg.cmd_vel)
    if cfg.distro not in DISTROS:
        raise ConfigError(f"distro: unknown '{cfg.distro}' (expected one of {list(DISTROS)})")
    if cfg.goal is not None:
        from tb3rl.bridge.core import check_goal

        try:
            check_goal(list(cfg.goal))
        except MalformedMessage as error:
            raise ConfigError(str(error)) from None


class _Node:
    """The drive's DDS side: readers, the command writer, the recording and the clock."""

    def __init__(self, cfg: Any, out_dir: Path) -> None:
        from tb3rl.bridge.dds import SENSOR_QOS, Participant
        from tb3rl.bridge.messages import Clock, LaserScan, Odometry, PoseStamped, Twist, TwistStamped
        from tb3rl.bridge.recording import Recorder

        self.cfg = cfg
        node = self.participant = Participant(cfg.dds)
        self.placements: Any = None  # initialpose and the simulated robot's echo: placement_writer()
        self.placed: Any = None
        self.placements_sent = 0
        self.readers = {
            "scan": node.reader("scan", LaserScan, **SENSOR_QOS),
            "odom": node.reader("odom", Odometry),
            "goal_pose": node.reader("goal_pose", PoseStamped),
        }
        self.clock = node.reader("clock", Clock) if cfg.use_sim_time else None
        self.stamped = cfg.cmd_vel == "twist_stamped"
        self.commands = node.writer("cmd_vel", TwistStamped if self.stamped else Twist)
        self.recorder = Recorder(out_dir / "bag", cfg.distro) if cfg.record else None
        self.sim_now, self.wall_start = 0.0, time.monotonic()

    def now(self) -> float:
        if self.clock is None:
            return time.monotonic() - self.wall_start
        from tb3rl.bridge.messages import seconds

        for message in take(self.clock):
            self.sim_now = max(self.sim_now, seconds(message.clock))
        return self.sim_now

    def message_time(self, message: Any, now: float) -> float:
        """On the simulated clock a message counts from its own stamp, which also moves the clock on (in
        lockstep the clock, odometry and scan of a step are published together and may arrive in any
        order); it is recorded at that stamp, so a replay sorts it where the drive's clock had it."""
        if self.clock is None:
            return now
        from tb3rl.bridge.messages import seconds

        stamped = seconds(message.header.stamp)
        self.sim_now = max(self.sim_now, stamped)
        return stamped

    def record(self, topic: str, message: Any, now: float) -> None:
        if self.recorder is not None:
            self.recorder.write(topic, message, now)

    def send(self, command: Command, now: float) -> None:
        from tb3rl.bridge.messages import Header, Twist, TwistStamped, Vector3, stamp
        from tb3rl.bridge.recording import OBSERVATION_TOPIC, Q_VALUES_TOPIC, float_array

        twist = Twist(linear=Vector3(x=command.linear), angular=Vector3(z=command.angular))
        message = (
            TwistStamped(header=Header(stamp=stamp(now), frame_id="base_link"), twist=twist) if self.stamped else twist
        )
        self.commands.write(message)
        self.record("/cmd_vel", message, now)
        if command.observation is not None:
            self.record(OBSERVATION_TOPIC, float_array(command.observation, "observation"), now)
        if command.q_values is not None:
            self.record(Q_VALUES_TOPIC, float_array(command.q_values, "q_values"), now)

    def placement_writer(self) -> Any:
        """``initialpose`` and the simulated robot's echo of it, for the protocol (tb3rl.bridge.protocol):
        made on first use."""
        from tb3rl.bridge.messages import PoseWithCovarianceStamped
        from tb3rl.bridge.sim_robot import PLACED_TOPIC

        if self.placements is None:
            self.placements = self.participant.writer("initialpose", PoseWithCovarianceStamped)
            self.placed = self.participant.reader(PLACED_TOPIC, PoseWithCovarianceStamped, reliable=True)
        return self.placements

    def stop_and_close(self) -> None:
        """A stop, sent a few times (best effort on the wire: a lost stop would leave the robot moving), then
        the recording closed."""
        for _ in range(3):
            self.send(Command(0.0, 0.0, "shutdown"), self.now())
            time.sleep(0.02)
        if self.recorder is not None:
            self.recorder.close()


def run_drive(cfg: Any, out_dir: Path) -> dict[str, Any]:
    """Drive until the goal is done (``exit_when_done``), ``max_seconds`` pass, Ctrl-C or SIGTERM; a stop is
    sent on the way out. The drive's summary (also ``drive.json``)."""
    from tb3rl.bridge.dds import require_cyclonedds

    require_cyclonedds()  # before the policy loads: a missing extra is the first thing to say
    check_drive_config(cfg)
    policy, contract = load_policy(cfg)
    driver = Driver(policy, contract, cfg.stale_after_s, simulated_clock=cfg.use_sim_time)
    node = _Node(cfg, out_dir)
    steps, reason = 0, "max_seconds"
    with sigterm_as_interrupt():
        try:
            if cfg.goal is not None:
                _take_goal(driver, node, list(cfg.goal), node.now())
            while cfg.max_seconds is None or node.now() < cfg.max_seconds:
                steps += tick(driver, node, cfg.max_seconds) == "policy"
                if cfg.exit_when_done and driver.status in ("goal reached", "collision reading"):
                    reason = driver.status
                    break
        except KeyboardInterrupt:
            reason = "interrupted"
        finally:
            node.stop_and_close()
    summary = {"status": driver.status, "ended_by": reason, "policy_steps": steps, "time_s": node.now()}
    if driver.odom is not None and driver.goal is not None:
        summary["final_distance_m"] = math.hypot(driver.goal[0] - driver.odom.x, driver.goal[1] - driver.odom.y)
    (out_dir / "drive.json").write_text(json.dumps(summary, indent=1))
    log.info(f"drive ended ({reason}): {driver.status} after {steps} policy steps, {summary['time_s']:.1f} s")
    return summary


def tick(driver: Driver, node: _Node, until: float | None = None) -> str | None:
    """One pass of the node's loop: take what arrived, step on a new scan (or stop on stale data), send;
    the reason of the command sent, if one was. Nothing is sent at or past ``until`` (``max_seconds``):
    the last step does not depend on whether that period's scan came in before the loop looked."""
    _receive(driver, node, node.now())
    now = node.now()  # on the simulated clock, the newest stamp received (a scan may overtake its clock)
    if until is not None and now >= until:
        return None
    command = driver.step(now) if driver.due(now) else driver.watchdog(now)
    if command is None:
        time.sleep(0.0005)
        return None
    node.send(command, now)
    return command.reason


def _take_goal(driver: Driver, node: _Node, goal: list[float], now: float) -> None:
    from tb3rl.bridge.messages import Header, Point, Pose, PoseStamped, stamp

    driver.set_goal(goal)
    message = PoseStamped(header=Header(stamp=stamp(now), frame_id="odom"), pose=Pose(position=Point(*goal, 0.0)))
    node.record("/goal_pose", message, now)
    log.info(f"goal [{goal[0]:.3f}, {goal[1]:.3f}] in odom")


def _receive(driver: Driver, node: _Node, now: float) -> None:
    """Take what arrived; a malformed message is one logged line and a stop, never a crash."""
    handlers = {"scan": (scan_of, driver.on_scan), "odom": (odom_of, driver.on_odom)}
    for name, reader in node.readers.items():
        for message in take(reader):
            try:
                if name == "goal_pose":
                    _take_goal(driver, node, goal_of(message), now)
                    continue
                at = node.message_time(message, now)
                node.record(f"/{name}", message, at)
                convert, handle = handlers[name]
                handle(convert(message), at)
            except MalformedMessage as error:
                log.warning(f"{error}; stopping until a good one arrives")
                if name == "goal_pose":
                    driver.goal, driver.status = None, "no goal"
                else:  # the last good one must not keep driving the robot
                    setattr(driver, name, None)
                node.send(Command(0.0, 0.0, "malformed message"), now)


def replay(cfg: Any, out_dir: Path) -> list[dict[str, Any]]:
    """The policy over a bag, open loop: a step where the drive took one (its recorded observations), or at
    every scan for a bag recorded elsewhere; each step's observation and action, also in ``replay.csv``."""
    from tb3rl.bridge.recording import OBSERVATION_TOPIC, read_bag

    if cfg.bag is None:
        raise ConfigError("bag: expected bag=<a rosbag2 folder>")
    policy, contract = load_policy(cfg)
    driver = Driver(policy, contract, stale_after_s=math.inf)  # a bag's gaps are not the replay's to judge
    if cfg.goal is not None:
        driver.set_goal(list(cfg.goal))
    # at one time, what arrived before what the drive did then (its loop recorded both with the same clock)
    messages = sorted(read_bag(Path(cfg.bag), cfg.distro), key=lambda m: (m[1], m[0] == OBSERVATION_TOPIC))
    drive_steps = any(topic == OBSERVATION_TOPIC for topic, _, _ in messages)
    rows: list[dict[str, Any]] = []
    for topic, now, message in messages:
        try:
            if topic.endswith("goal_pose") and cfg.goal is None:
                driver.set_goal(goal_of(message))
            elif topic.endswith("/scan"):
                driver.on_scan(scan_of(message), now)
            elif topic.endswith("/odom"):
                driver.on_odom(odom_of(message), now)
        except MalformedMessage as error:
            log.warning(f"{topic} at {now:.3f} s: {error}")
        if (topic == OBSERVATION_TOPIC) if drive_steps else topic.endswith("/scan"):
            rows.append(_replay_row(driver.step(now), now))
    _write_replay(out_dir / "replay.csv", rows)
    return rows


def _replay_row(command: Command, now: float) -> dict[str, Any]:
    row = {"time_s": now, "reason": command.reason, "action": command.action, "linear": command.linear}
    row["angular"] = command.angular
    if command.observation is not None:
        row["heading"], row["distance"] = float(command.observation[-2]), float(command.observation[-1])
        row["ranges"] = " ".join(f"{v:.3f}" for v in command.observation[:-2])
    action = "-" if command.action is None else command.action
    log.info(
        f"t={now:8.3f} s  action {action}  ({command.linear:.2f} m/s, {command.angular:+.2f} rad/s)  {command.reason}"
    )
    return row


def _write_replay(path: Path, rows: list[dict[str, Any]]) -> None:
    from tb3rl.files import open_for_writing

    columns = ["time_s", "reason", "action", "linear", "angular", "heading", "distance", "ranges"]
    with open_for_writing(path, "w") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
