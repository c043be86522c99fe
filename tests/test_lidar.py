"""The LDS-01 model against hand-computed ranges (noise off), on both backends."""

from __future__ import annotations

import math

import pytest
import torch

from tb3rl import robot
from tb3rl.envs.config import EnvConfig
from tb3rl.envs.task import make_simulator
from tb3rl.worlds import load_world

from .helpers import make_world

TOL = 1e-3
OFFSET = -robot.LIDAR_MOUNT_OFFSET  # 0.032 m behind the axle


def scan_at(world, backend: str, pose: tuple[float, float, float]) -> torch.Tensor:
    sim = make_simulator(world, 1, EnvConfig(sim=backend), torch.device("cpu"))
    sim.reset(torch.tensor([0]), torch.tensor([pose], dtype=torch.float64))
    return sim.scan()[0].double()


def test_beam_angles_follow_gazebo_spacing() -> None:
    angles = robot.beam_angles()
    assert len(angles) == 24
    assert angles[0] == 0.0
    assert angles[-1] == pytest.approx(2 * math.pi)
    assert angles[1] - angles[0] == pytest.approx(2 * math.pi / 23)


def test_facing_a_wall(backend: str) -> None:
    world = load_world("first")  # inner wall faces at +-1.85 m
    ranges = scan_at(world, backend, (0.0, 0.0, 0.0))
    assert ranges[0] == pytest.approx(1.85 + OFFSET, abs=TOL)
    assert ranges[23] == pytest.approx(1.85 + OFFSET, abs=TOL)  # last beam also faces forward
    # beam 11 points almost straight back at the -1.85 wall, from the lidar 0.032 m behind the axle
    angle = 11 * 2 * math.pi / 23
    assert ranges[11] == pytest.approx((1.85 - OFFSET) / abs(math.cos(angle)), abs=TOL)
    turned = scan_at(world, backend, (0.0, 0.0, math.pi / 2))
    assert turned[0] == pytest.approx(1.85 + OFFSET, abs=TOL)


def test_mount_offset_moves_with_heading(backend: str) -> None:
    world = load_world("first")
    # at (1, 0) facing backwards (yaw pi) the lidar sits at x = 1.032
    ranges = scan_at(world, backend, (1.0, 0.0, math.pi))
    assert ranges[0] == pytest.approx(1.85 + 1.0 + OFFSET, abs=TOL)


def test_cylinder(backend: str) -> None:
    world = make_world([{"kind": "circle", "center": [1.0, 0.0], "radius": 0.2}])
    ranges = scan_at(world, backend, (0.0, 0.0, 0.0))
    assert ranges[0] == pytest.approx(1.0 - 0.2 + OFFSET, abs=TOL)
    # a beam that grazes past: beam 1 is 15.65 deg off the axis; the tangent angle is asin(0.2/1.032)
    angle = 2 * math.pi / 23
    assert angle > math.asin(0.2 / (1.0 + OFFSET))
    assert math.isinf(ranges[1])


def test_rotated_box(backend: str) -> None:
    world = make_world([{"kind": "box", "center": [1.0, 0.0], "size": [0.4, 0.4], "yaw_deg": 45}])
    ranges = scan_at(world, backend, (0.0, 0.0, 0.0))
    corner = 1.0 - 0.2 * math.sqrt(2)
    assert ranges[0] == pytest.approx(corner + OFFSET, abs=TOL)


def test_out_of_range_reads_infinite_and_the_task_substitutes(backend: str) -> None:
    world = make_world([])  # walls 10 m away: beyond the 3.5 m range
    ranges = scan_at(world, backend, (0.0, 0.0, 0.0))
    assert torch.isinf(ranges).all()
    from tb3rl.envs.task import NavTask

    task = NavTask(world, EnvConfig(sim=backend, lidar_noise_std=0.0), 1)
    observation = task.reset().observation[0]
    assert torch.all(observation[:24] == 2.5)  # authors: inf -> 2.5
    clipped = NavTask(world, EnvConfig(sim=backend, lidar_noise_std=0.0, lidar_beyond_range_value=None), 1)
    assert torch.all(clipped.reset().observation[0, :24] == 3.5)


def test_noise_is_seeded_and_has_the_configured_spread() -> None:
    from tb3rl.envs.task import NavTask

    world = load_world("first")

    def readings(seed: int) -> torch.Tensor:
        task = NavTask(world, EnvConfig(lidar_noise_std=0.01), 512, seed=seed)
        return task.reset().observation[:, 0]

    first, again, other = readings(1), readings(1), readings(2)
    assert torch.equal(first, again)
    assert not torch.equal(first, other)
    assert first.std().item() == pytest.approx(0.01, rel=0.15)
    assert first.mean().item() == pytest.approx(1.85 + OFFSET, abs=0.002)
