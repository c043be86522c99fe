"""The robot-side core against hand-computed cases: scans of any layout and convention become the policy's
beams by angle, odometry and a goal become its heading and distance, and the driver stops when it must."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from tb3rl import robot
from tb3rl.bridge.core import (
    Command,
    Contract,
    Driver,
    MalformedMessage,
    Odom,
    Scan,
    check_goal,
    goal_observation,
    scan_to_beams,
)
from tb3rl.envs.config import EnvConfig
from tb3rl.sim.torch_sim import TorchSimulator

from .helpers import make_world

C = EnvConfig()
CONTRACT = Contract.from_env(C)
DEG = math.pi / 180


def lds01(ranges: list[float]) -> Scan:
    """LDS-01: 360 rays at 1 degree from 0, 0.12-3.5 m, 0.0 for no return."""
    return Scan(0.0, DEG, 0.12, 3.5, np.asarray(ranges, dtype=np.float32))


def test_lds01_beams_take_the_ray_nearest_each_training_angle() -> None:
    ranges = [0.5 + 0.005 * k for k in range(360)]  # ray k reads a value that names it
    beams = scan_to_beams(lds01(ranges), CONTRACT)
    # beam i is at i * 360/23 degrees: beam 1 at 15.65 -> ray 16, beam 11 at 172.17 -> 172, beam 23 at 360 -> 0
    for beam, ray in ((0, 0), (1, 16), (2, 31), (11, 172), (12, 188), (22, 344), (23, 0)):
        assert beams[beam] == pytest.approx(0.5 + 0.005 * ray), beam


def test_lds01_no_return_reads_beyond_range_and_a_zero_beside_close_readings_is_too_close() -> None:
    ranges = [2.0] * 360
    ranges[16] = 0.0  # beam 1's ray: an isolated 0.0 among far readings, no return
    ranges[172] = 0.0  # beam 11's ray: a 0.0 beside readings of 0.15 m, an obstacle in the blind zone
    ranges[171] = ranges[173] = 0.15
    ranges[188] = 3.4  # beam 12 within range: itself
    beams = scan_to_beams(lds01(ranges), CONTRACT)
    assert beams[1] == C.lidar_beyond_range_value
    assert beams[11] == C.lidar_below_range_value
    assert beams[12] == pytest.approx(3.4)
    assert beams[5] == pytest.approx(2.0)


def test_lds02_picks_by_angle_from_any_first_angle_and_skips_empty_bins() -> None:
    count, first = 455, 0.3  # LDS-02: the count and first angle follow the rotation speed
    increment = 2 * math.pi / count
    ranges = np.full(count, 1.5, dtype=np.float32)
    nearest = round((2 * math.pi / 23 - first) / increment)  # beam 1's nearest ray
    ranges[nearest] = np.nan  # an empty bin: the next nearest ray is used, never a collision reading
    ranges[nearest + 1], ranges[nearest - 1] = 1.25, 1.75
    gap = 2 * math.pi / 23 - (first + nearest * increment)
    expected = 1.25 if gap > 0 else 1.75  # the neighbour on the beam's side is nearer
    beam_5 = round((5 * 2 * math.pi / 23 - first) / increment)
    ranges[beam_5 - 20 : beam_5 + 21] = np.nan  # every ray within half a beam spacing empty: no return
    ranges[0] = 5.0  # LDS-02 reads up to 8 m: beyond the training's 3.5 m
    ranges[1] = 0.05  # and from 0 m: below the training's 0.12 m
    beams = scan_to_beams(Scan(first, increment, 0.0, 100.0, ranges), CONTRACT)
    assert beams[1] == pytest.approx(expected)
    assert beams[5] == C.lidar_beyond_range_value
    assert beams[0] == pytest.approx(1.5)  # 0 degrees: nearer ray 454 (at 359.6) than ray 0 (at 17.2)
    far = scan_to_beams(Scan(0.0, increment, 0.0, 100.0, np.where(np.arange(count) == 0, 5.0, 1.0)), CONTRACT)
    near = scan_to_beams(Scan(0.0, increment, 0.0, 100.0, np.where(np.arange(count) == 0, 0.05, 1.0)), CONTRACT)
    assert far[0] == C.lidar_beyond_range_value and near[0] == C.lidar_below_range_value


def test_a_scan_in_decreasing_angle_order_and_infinities_follow_ros_conventions() -> None:
    ranges = np.full(360, 1.0, dtype=np.float32)
    ranges[344] = np.inf  # reversed order: ray k is at -k degrees, so beam 1's 15.65 degrees is ray 344 (16)
    ranges[188] = -np.inf  # and beam 11's 172.17 is ray 188 (172); REP 117: -inf is "too close"
    beams = scan_to_beams(Scan(0.0, -DEG, 0.12, 3.5, ranges), CONTRACT)
    assert beams[1] == C.lidar_beyond_range_value
    assert beams[11] == C.lidar_below_range_value


@pytest.mark.parametrize(
    ("scan", "message"),
    [
        (Scan(0.0, DEG, 0.12, 3.5, np.zeros(0, np.float32)), "0 ranges"),
        (Scan(math.nan, DEG, 0.12, 3.5, np.ones(360, np.float32)), "must be finite"),
        (Scan(0.0, 0.0, 0.12, 3.5, np.ones(360, np.float32)), "do not fit one turn"),
        (Scan(0.0, DEG, 0.12, 3.5, np.ones(720, np.float32)), "do not fit one turn"),
        (Scan(0.0, DEG, 3.5, 0.12, np.ones(360, np.float32)), "range_min < range_max"),
    ],
)
def test_a_malformed_scan_is_one_line(scan: Scan, message: str) -> None:
    with pytest.raises(MalformedMessage, match=message):
        scan_to_beams(scan, CONTRACT)


def test_the_lidar_mount_offset_is_where_the_rays_start() -> None:
    """A wall 0.3 m behind the centre is 0.268 m behind the lidar: the rear beams read from there."""
    world = make_world([{"kind": "segment", "start": [-0.3, -5.0], "end": [-0.3, 5.0]}])
    sim = TorchSimulator(world, 1, dtype=torch.float64)
    sim.reset(torch.tensor([0]), torch.tensor([[0.0, 0.0, 0.0]], dtype=torch.float64))
    rays = sim.scan_at(torch.arange(360, dtype=torch.float64) * DEG)[0].numpy()
    beams = scan_to_beams(lds01(np.where(np.isfinite(rays), rays, 0.0).tolist()), CONTRACT)
    behind = 0.3 + robot.LIDAR_MOUNT_OFFSET
    for beam, ray in ((11, 172), (12, 188)):
        assert beams[beam] == pytest.approx(behind / abs(math.cos(ray * DEG)), abs=1e-6)


def test_odometry_and_a_goal_give_the_tasks_heading_and_distance() -> None:
    odom = Odom.from_quaternion(1.0, 1.0, 0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4))  # facing +y
    assert odom.yaw == pytest.approx(math.pi / 2)
    assert goal_observation(odom, (1.0, 2.0), CONTRACT) == pytest.approx((0.0, 1.0))
    assert goal_observation(odom, (0.0, 1.0), CONTRACT) == pytest.approx((math.pi / 2, 1.0))
    heading, distance = goal_observation(odom, (1.0 - 1.2345, 1.0), CONTRACT)  # behind-left, rounded to 0.01
    assert heading == pytest.approx(math.pi / 2, abs=1e-6) and distance == pytest.approx(1.23)
    with pytest.raises(MalformedMessage, match="odom"):
        Odom.from_quaternion(math.nan, 0.0, 0.0, 0.0, 0.0, 1.0)
    with pytest.raises(MalformedMessage, match="odom"):
        Odom.from_quaternion(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("goal", [[math.nan, 0.0], [1e9, 0.0], [1.0], [1.0, 2.0, 3.0], ["a", 1.0]])
def test_a_goal_outside_any_sensible_range_is_refused(goal: list) -> None:
    with pytest.raises(MalformedMessage, match="goal"):
        check_goal(goal)


def _driver() -> tuple[Driver, list[np.ndarray]]:
    seen: list[np.ndarray] = []

    def policy(observation: np.ndarray) -> tuple[np.ndarray, int]:
        seen.append(observation)
        return np.arange(5, dtype=np.float32), 4

    return Driver(policy, CONTRACT), seen


def test_the_driver_acts_once_per_scan_and_stops_within_one_period_of_a_missed_scan() -> None:
    driver, seen = _driver()
    driver.set_goal([2.0, 0.0])
    driver.on_odom(Odom(0.0, 0.0, 0.0), 0.0)
    driver.on_scan(lds01([2.0] * 360), 0.0)
    assert driver.due(0.0)
    command = driver.step(0.0)
    assert (command.linear, command.angular, command.action) == (C.linear_velocity, 1.5, 4)
    assert seen[0][-2:].tolist() == pytest.approx([0.0, 2.0])
    assert not driver.due(0.1) and driver.watchdog(0.1) is None  # the same scan: no second action
    driver.on_odom(Odom(0.0, 0.0, 0.0), 0.2)
    assert driver.watchdog(0.25) is None  # the next scan is late, not yet stale
    stop = driver.watchdog(0.31)  # 1.5 periods without a new scan: a stop, one period after it was due
    assert stop is not None and stop.is_stop and stop.reason == "stale scan"
    assert len(seen) == 1


def test_on_a_simulated_clock_the_driver_waits_for_odometry_as_new_as_the_scan() -> None:
    """In lockstep a step's scan and odometry share a stamp and arrive in either order; a stop sent before
    the robot has spoken would answer a period the policy never saw (both made a replay differ)."""
    driver, seen = _driver()
    driver.simulated_clock = True
    driver.set_goal([2.0, 0.0])
    assert driver.watchdog(0.4) is None  # the clock runs ahead of the first scan: nothing is stale yet
    driver.on_scan(lds01([2.0] * 360), 0.4)
    assert not driver.due(0.4)  # the scan of 0.4 is in, its odometry not yet
    driver.on_odom(Odom(0.0, 0.0, 0.0), 0.4)
    assert driver.due(0.4) and driver.step(0.4).reason == "policy" and len(seen) == 1
    driver.on_scan(lds01([0.5] * 360), 0.2)  # an older scan that arrives late is dropped
    assert driver.scan_time == 0.4 and driver.scan.min() > 1.0
    plain, _ = _driver()
    plain.set_goal([2.0, 0.0])
    assert plain.watchdog(0.4).reason == "stale scan"  # on a wall clock, no data yet is a stop


def test_the_driver_stops_at_the_goal_and_on_a_collision_reading() -> None:
    driver, _ = _driver()
    driver.set_goal([0.2, 0.0])
    driver.on_odom(Odom(0.0, 0.0, 0.0), 0.0)
    driver.on_scan(lds01([2.0] * 360), 0.0)
    assert driver.step(0.0).reason == "goal reached" and driver.step(0.2).is_stop
    driver.set_goal([2.0, 0.0])
    ranges = [2.0] * 360
    ranges[94], ranges[93], ranges[95] = 0.0, 0.13, 0.14  # beam 6's ray: an obstacle in the blind zone
    driver.on_scan(lds01(ranges), 0.2)
    command = driver.step(0.2)
    assert command.reason == "collision reading" and command.is_stop
    assert isinstance(command, Command) and driver.step(0.4).reason == "collision reading"
    driver.set_goal([0.0, 0.0])  # a collision outranks the goal, as in the task
    driver.on_odom(Odom(0.0, 0.0, 0.0), 0.6)
    driver.on_scan(lds01(ranges), 0.6)
    assert driver.step(0.6).reason == "collision reading"
    ranges[93] = ranges[95] = 2.0  # the same 0.0 among far readings: no return, drive on
    driver.set_goal([2.0, 0.0])
    driver.on_odom(Odom(0.0, 0.0, 0.0), 0.8)
    driver.on_scan(lds01(ranges), 0.8)
    assert driver.step(0.8).reason == "policy"
    lds02 = Scan(0.0, DEG, 0.0, 100.0, np.asarray(ranges, np.float32))
    lds02.ranges[100] = 0.05  # between beams, 0.064 m from the centre: on the body (0.105 m), a contact
    driver.on_scan(lds02, 1.0)
    driver.on_odom(Odom(0.0, 0.0, 0.0), 1.0)
    assert driver.step(1.0).reason == "collision reading"


def test_the_simulated_robots_scan_reduced_to_24_is_the_simulators_rays_at_the_picked_angles() -> None:
    """Noise off, at random free poses of the first world: the LDS-01 scan tb3rl-sim-robot publishes,
    reduced by the bridge, equals the simulator's own rays cast at the picked rays' angles (1e-4 m, float32)."""
    from tb3rl.bridge.sim_robot import SimulatedBurger
    from tb3rl.worlds import load_world

    world = load_world("first")
    picked = torch.tensor([round(a / DEG) % 360 for a in robot.beam_angles()], dtype=torch.float64) * DEG
    generator = torch.Generator().manual_seed(3)
    for _ in range(20):
        x, y = (torch.rand(2, generator=generator, dtype=torch.float64) * 3 - 1.5).tolist()
        yaw = float(torch.rand(1, generator=generator) * 2 * math.pi - math.pi)
        if world_clearance(world, (x, y)) < robot.BODY_RADIUS:
            continue
        burger = SimulatedBurger(world, (x, y, yaw), noise_std=0.0, seed=0)
        beams = scan_to_beams(Scan(0.0, burger.increment, 0.12, 3.5, np.asarray(burger.scan(), np.float32)), CONTRACT)
        exact = burger.sim.scan_at(picked)[0].numpy()
        exact = np.where(exact > C.lidar_range_max, C.lidar_beyond_range_value, exact)
        exact = np.where(exact < C.lidar_range_min, C.lidar_below_range_value, exact)
        assert np.abs(beams - exact).max() <= 1e-4


def world_clearance(world: object, point: tuple[float, float]) -> float:
    from tb3rl.sim.geometry import WorldGeometry

    return WorldGeometry.from_world(world).clearance_of(point)
