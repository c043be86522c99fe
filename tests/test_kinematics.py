"""Differential-drive kinematics and contact, on both backends."""

from __future__ import annotations

import math

import pytest
import torch

from tb3rl.envs.config import EnvConfig
from tb3rl.envs.task import make_simulator
from tb3rl.worlds import load_world

from .helpers import make_world


def drive(world, backend: str, pose, angular: float, steps: int, **config) -> list[torch.Tensor]:
    sim = make_simulator(world, 1, EnvConfig(sim=backend, **config), torch.device("cpu"))
    sim.reset(torch.tensor([0]), torch.tensor([pose], dtype=torch.float64))
    poses = []
    for _ in range(steps):
        sim.step(torch.tensor([0.15]), torch.tensor([angular]))
        poses.append(sim.poses()[0].double())
    return poses


def test_straight_line_distance_without_acceleration_limit(backend: str) -> None:
    poses = drive(load_world("first"), backend, (0.0, 0.0, 0.0), 0.0, 10, max_wheel_acceleration=1e9)
    assert poses[-1][0] == pytest.approx(0.15 * 2.0, abs=1e-6)
    assert poses[-1][1] == pytest.approx(0.0, abs=1e-9)


def test_straight_line_distance_with_acceleration_limit(backend: str) -> None:
    # wheels gain 1 m/s^2 * 0.02 s = 0.02 m/s per sub-step until they reach 0.15 m/s
    expected = sum(min(0.02 * k, 0.15) * 0.02 for k in range(1, 101))
    poses = drive(load_world("first"), backend, (0.0, 0.0, 0.0), 0.0, 10)
    assert poses[-1][0] == pytest.approx(expected, abs=1e-6)
    assert expected < 0.3


def test_turning_radius_is_v_over_omega(backend: str) -> None:
    omega = 0.75
    radius = 0.15 / omega
    period_steps = round(2 * math.pi / omega / 0.2)
    poses = drive(load_world("first"), backend, (0.0, 0.0, 0.0), omega, period_steps, max_wheel_acceleration=1e9)
    # counter-clockwise circle about (0, r): every pose is r from the centre, and the loop closes
    for pose in poses:
        assert math.hypot(pose[0], pose[1] - radius) == pytest.approx(radius, abs=2e-3)
    diameter = max(math.hypot(p[0], p[1]) for p in poses)
    assert diameter == pytest.approx(2 * radius, abs=3e-3)


@pytest.mark.parametrize("heading_deg", [-75, -45, -20, 0, 10, 35, 60, 80])
def test_no_tunnelling_through_a_thin_wall(backend: str, heading_deg: float) -> None:
    world = make_world([{"kind": "segment", "start": [1.0, -10.0], "end": [1.0, 10.0]}])
    poses = drive(world, backend, (0.5, 0.0, math.radians(heading_deg)), 0.0, 150, max_wheel_acceleration=1e9)
    # keep pushing long after contact: the body must stay on its side of the wall
    tolerance = 1e-6 if backend == "torch" else 5e-3  # pymunk resolves contacts with a small overlap
    assert all(p[0] <= 1.0 - 0.105 + tolerance for p in poses)


@pytest.mark.parametrize("backend", ["torch", "pymunk"])
@pytest.mark.parametrize("num_envs", [1, 3])
def test_poses_are_copies_with_wrapped_yaw(backend: str, num_envs: int) -> None:
    # the torch backend stores poses as [3, N] rows; its [N, 3] answer must not alias them
    sim = make_simulator(load_world("first"), num_envs, EnvConfig(sim=backend), torch.device("cpu"))
    placed = torch.tensor([[0.1 * i, -0.2, 3 * math.pi / 2] for i in range(num_envs)])
    sim.reset(torch.arange(num_envs), placed)
    expected = placed.clone()
    expected[:, 2] = -math.pi / 2
    pose = sim.poses()
    torch.testing.assert_close(pose, expected, atol=1e-6, rtol=0, check_dtype=False)
    pose += 1.0
    torch.testing.assert_close(sim.poses(), expected, atol=1e-6, rtol=0, check_dtype=False)
    torch.testing.assert_close(
        sim.poses(torch.tensor([num_envs - 1])), expected[-1:], atol=1e-6, rtol=0, check_dtype=False
    )
