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


# ---- the third world's two layouts (paper-facts section 5): ranges near what moved


def _facing(world_name: str, backend: str, pose: tuple[float, float, float]) -> float:
    return float(scan_at(load_world(world_name), backend, pose)[0])


def test_third_world_walls_sit_closer_to_the_start(backend: str) -> None:
    # from the start (0.5, -0.5) facing west / north the lidar is 0.532 m from x = 0 / y = 0;
    # the log-consistent walls are at x = 0.1 and y = -0.1
    for yaw in (math.pi, math.pi / 2):
        assert _facing("third", backend, (0.5, -0.5, yaw)) == pytest.approx(0.532 - 0.1, abs=TOL)
        assert _facing("third_lab4m", backend, (0.5, -0.5, yaw)) == pytest.approx(0.532, abs=TOL)
    # east and south walls move out by 0.1 m: facing east from (3.5, -0.5) the lidar is at 3.468
    assert _facing("third", backend, (3.5, -0.5, 0.0)) == pytest.approx(4.2 - 3.468, abs=TOL)
    assert _facing("third_lab4m", backend, (3.5, -0.5, 0.0)) == pytest.approx(4.1 - 3.468, abs=TOL)


def test_third_world_small_box_moved_west(backend: str) -> None:
    # the 0.24 m box's west face: x = 3.12 - 0.12 = 3.0 (log-consistent), 3.15 (first layout)
    pose = (2.6, -1.877, 0.0)  # lidar at x = 2.568
    assert _facing("third", backend, pose) == pytest.approx(3.0 - 2.568, abs=TOL)
    assert _facing("third_lab4m", backend, pose) == pytest.approx(3.15 - 2.568, abs=TOL)


def test_third_world_turned_box(backend: str) -> None:
    # facing the long side of the box at (1.807, -1.558), 0.95 x 0.4 at -124.5 deg, from 0.6 m
    # off its centre along the side's normal: the lidar is 0.632 m out, the face 0.2 m
    yaw_box = math.radians(-124.5)
    normal = (-math.sin(yaw_box), math.cos(yaw_box))
    x, y = 1.807 - 0.6 * normal[0], -1.558 - 0.6 * normal[1]
    heading = math.atan2(normal[1], normal[0])
    assert _facing("third", backend, (x, y, heading)) == pytest.approx(0.632 - 0.2, abs=TOL)
    assert abs(_facing("third_lab4m", backend, (x, y, heading)) - 0.432) > 0.05  # it was elsewhere
