"""``tb3rl-drive protocol=<world>``: the paper's test protocol over the wire, against tb3rl-sim-robot.

Each of the world's test goals ``trials_per_goal`` times: the robot is put at the world's start through
``initialpose`` (RViz's "2D Pose Estimate", which tb3rl-sim-robot obeys), the goal is set, and the drive runs
until the goal is reached, a collision reading stops it, or ``max_steps`` policy steps pass (the task's idle
limit). Outcomes are the drive's own judgement, from what a robot sees; tb3rl-sim-robot's ``contacts.json``
adds what only the simulator knows (body contact), for comparing with the in-process protocol.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

from tb3rl.bridge.core import Driver
from tb3rl.errors import UserInputError

PLACEMENT_TIMEOUT_S = 30.0  # wall seconds for the robot to show up where it was put


def run_protocol(cfg: Any, out_dir: Path) -> dict[str, Any]:
    """Every trial of the protocol in ``cfg.protocol``'s world; the summary (also ``protocol.json``)."""
    from tb3rl.bridge.dds import require_cyclonedds, sigterm_as_interrupt
    from tb3rl.bridge.drive import _Node, check_drive_config, load_policy
    from tb3rl.training.evaluate import summarise_trials
    from tb3rl.worlds import world_from_config

    require_cyclonedds()
    check_drive_config(cfg)
    world = world_from_config(cfg.protocol)
    policy, contract = load_policy(cfg)
    driver = Driver(policy, contract, cfg.stale_after_s, simulated_clock=cfg.use_sim_time)
    node = _Node(cfg, out_dir)
    trials: list[dict[str, Any]] = []
    started = time.monotonic()
    with sigterm_as_interrupt():
        try:
            for goal_index, goal in enumerate(world.test_goals):
                for _ in range(cfg.trials_per_goal):
                    _place(driver, node, world.start.as_tuple())
                    outcome, seconds, steps = _trial(driver, node, list(goal), cfg.max_steps)
                    record = {"goal_index": goal_index, "outcome": outcome, "time": round(seconds, 3), "steps": steps}
                    trials.append(record)  # times from nanosecond stamps: to the millisecond
        finally:
            node.stop_and_close()
    summary = summarise_trials(trials, world.test_goals)
    summary.update({"world": world.name, "trials_per_goal": cfg.trials_per_goal, "trial_outcomes": trials})
    summary["wall_seconds"] = time.monotonic() - started
    (out_dir / "protocol.json").write_text(json.dumps(summary, indent=1))
    return summary


def _place(driver: Driver, node: Any, pose: tuple[float, float, float]) -> None:
    """``initialpose`` until odometry shows the robot there (answering every scan with a stop meanwhile)."""
    from tb3rl.bridge.dds import take
    from tb3rl.bridge.drive import tick
    from tb3rl.bridge.messages import (
        Header,
        Point,
        Pose,
        PoseWithCovariance,
        PoseWithCovarianceStamped,
        Time,
        yaw_orientation,
    )

    x, y, yaw = pose
    placed = PoseWithCovariance(pose=Pose(position=Point(x, y, 0.0), orientation=yaw_orientation(yaw)))
    node.placements_sent += 1  # the stamp names the placement: a repeat of it is not a second one
    header = Header(stamp=Time(sec=node.placements_sent), frame_id="odom")
    message = PoseWithCovarianceStamped(header=header, pose=placed)
    writer = node.placement_writer()
    driver.goal, driver.status = None, "no goal"
    deadline, sent, asked, placed_at = time.monotonic() + PLACEMENT_TIMEOUT_S, -math.inf, math.inf, math.inf
    while time.monotonic() < deadline:
        if time.monotonic() - sent > 5.0 and placed_at == math.inf:  # reliable: repeated only if it seems lost
            writer.write(message)
            sent, asked = time.monotonic(), node.now()
        for echo in take(node.placed):  # the robot's word: on its clock, stamped with the period it took effect
            at = node.message_time(echo, node.now())
            placed_at = min(placed_at, at) if at >= asked else placed_at
        tick(driver, node)
        seen = driver.odom is not None and driver.odom_time >= placed_at and _at(driver.odom, pose)
        if seen and driver.last_step_time >= driver.scan_time >= placed_at:
            return  # the placement's own scan answered (with a stop): the trial's first step is the next scan
    raise UserInputError(f"protocol: the robot did not show up at the start within {PLACEMENT_TIMEOUT_S:g} s")


def _at(odom: Any, pose: tuple[float, float, float]) -> bool:
    x, y, yaw = pose
    return math.hypot(odom.x - x, odom.y - y) < 1e-3 and abs(math.remainder(odom.yaw - yaw, 2 * math.pi)) < 1e-3


def _trial(driver: Driver, node: Any, goal: list[float], max_steps: int) -> tuple[str, float, int]:
    """(outcome, seconds of the followed clock, policy steps) of one trial from where the robot stands."""
    from tb3rl.bridge.drive import tick

    driver.set_goal(goal)
    start, steps, heard = driver.last_step_time, 0, time.monotonic()  # the scan _place answered last
    while steps < max_steps:
        reason = tick(driver, node)
        steps += reason == "policy"
        heard = time.monotonic() if reason is not None else heard
        if time.monotonic() - heard > PLACEMENT_TIMEOUT_S:
            raise UserInputError(f"protocol: no scan for {PLACEMENT_TIMEOUT_S:g} s; is tb3rl-sim-robot running?")
        if driver.status == "goal reached":
            return "success", driver.last_step_time - start, steps
        if driver.status == "collision reading":
            return "collision", driver.last_step_time - start, steps
    return "timeout", driver.last_step_time - start, steps
