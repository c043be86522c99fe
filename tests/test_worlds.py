"""World files: the built-ins load, and each kind of bad file gets its own one-line error."""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import Any

import pytest
import yaml

from tb3rl.worlds import WORLD_DIR, WorldError, load_world, parse_world

BASE: dict[str, Any] = {
    "name": "bad",
    "arena": {"x": [-2.0, 2.0], "y": [-2.0, 2.0]},
    "start": {"x": 0.0, "y": 0.0},
    "goal_region": {"x": [-1.5, 1.5], "y": [-1.5, 1.5]},
    "test_goals": [[1.0, 1.0]],
    "obstacles": [{"kind": "circle", "center": [-1.0, 1.0], "radius": 0.2}],
}


def variant(**changes: Any) -> dict[str, Any]:
    data = copy.deepcopy(BASE)
    data.update(changes)
    return data


STAGES = [f"robotis_stage{n}" for n in (1, 2, 3, 4)] + ["robotis_stage3_ros1", "robotis_stage4_ros1"]
ALIASES = {"robotis_stage1_ros1": "first", "robotis_stage2_ros1": "second"}  # ROS 1 stages 1-2: the paper's
WORLDS = ["first", "second", "third", "third_lab4m", *STAGES]


@pytest.mark.parametrize("name", WORLDS)
def test_builtin_worlds_load(name: str) -> None:
    world = load_world(name)
    assert world.name == name
    assert len(world.test_goals) == 4


def test_builtin_worlds_match_the_group_folder() -> None:
    stems = sorted(p.stem for p in WORLD_DIR.glob("*.yaml"))
    assert stems == sorted(["file", *WORLDS, *ALIASES])  # file.yaml: world=<path>.yaml
    assert {alias: load_world(alias).name for alias in ALIASES} == ALIASES
    with pytest.raises(WorldError, match=r"unknown world 'file' \(expected one of \['first', 'robotis_stage1'"):
        load_world("file")


def test_world_from_any_path(tmp_path: Path) -> None:
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(BASE))
    assert load_world(path).name == "bad"


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (
            variant(obstacles=[{"kind": "box", "center": [5.0, 0.0], "size": [0.4, 0.4]}]),
            r"obstacles\[0\] \(box at \(5, 0\)\) lies outside the arena",
        ),
        (
            variant(obstacles=[{"kind": "circle", "center": [0.0, 0.0], "radius": 0.3}]),
            r"start pose \[0.0, 0.0\] is inside an obstacle",
        ),
        (
            variant(obstacles=[{"kind": "circle", "center": [0.2, 0.0], "radius": 0.1}]),
            r"start pose .* is 0.100 m from an obstacle; it needs at least the robot radius",
        ),
        (variant(test_goals=[[-1.0, 1.0]]), r"test_goals\[0\] \[-1.0, 1.0\] is inside an obstacle"),
        (variant(test_goals=[[3.0, 0.0]]), r"test_goals\[0\] \[3.0, 0.0\] is outside the arena"),
        (
            variant(obstacles=[{"kind": "circle", "center": [1.0, 0.0], "radius": -0.2}]),
            r"obstacles\[0\].radius: expected a positive size, got -0.2",
        ),
        (
            variant(obstacles=[{"kind": "box", "center": [1.0, 0.0], "size": [0.4, -1]}]),
            r"obstacles\[0\].size: expected a positive size",
        ),
        (
            variant(obstacles=[{"kind": "triangle", "center": [1.0, 0.0]}]),
            r"obstacles\[0\]: unknown shape kind 'triangle'",
        ),
        (
            variant(obstacles=[{"kind": "circle", "centre": [1.0, 0.0], "radius": 0.2}]),
            r"obstacles\[0\]: unknown key 'centre'",
        ),
        (variant(colour="red"), r"unknown key 'colour'"),
        (
            variant(obstacles=[{"kind": "polygon", "points": [[0.5, 0.5], [1.0, 0.5]]}]),
            r"expected at least 3 points",
        ),
        (
            variant(arena={"x": [2.0, -2.0], "y": [-2.0, 2.0]}),
            r"arena.x: expected \[low, high\] with low < high",
        ),
        (
            variant(obstacles=[{"kind": "segment", "start": [1.0, 0.0], "end": [1.0, 0.0]}]),
            r"needs distinct start and end",
        ),
    ],
)
def test_bad_worlds_are_rejected_with_a_clear_message(data: dict[str, Any], message: str) -> None:
    with pytest.raises(WorldError, match=message) as error:
        parse_world(data)
    assert "\n" not in str(error.value)


def test_unknown_world_name_lists_the_known_ones() -> None:
    with pytest.raises(WorldError, match=r"unknown world 'fourth' \(expected one of \['first', 'robotis_stage1'"):
        load_world("fourth")


def test_corrupt_world_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: [unclosed\n")
    with pytest.raises(WorldError, match="is not valid YAML"):
        load_world(path)


def test_non_convex_polygon_is_solid() -> None:
    from tb3rl.sim.geometry import WorldGeometry

    l_shape = [[0.5, 0.5], [1.5, 0.5], [1.5, 0.7], [0.7, 0.7], [0.7, 1.5], [0.5, 1.5]]
    world = parse_world(variant(obstacles=[{"kind": "polygon", "points": l_shape}], test_goals=[[-1.0, -1.0]]))
    geometry = WorldGeometry.from_world(world)
    assert geometry.clearance_of((0.6, 1.0)) < 0  # inside the upright of the L
    assert geometry.clearance_of((1.0, 1.0)) == pytest.approx(0.3)  # in the notch, outside


def test_world_files_are_bounded(tmp_path: Path) -> None:
    bomb = tmp_path / "bomb.yaml"
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}]" for i in range(1, 30)]
    bomb.write_text("\n".join(lines) + "\n")
    with pytest.raises(WorldError, match="uses YAML aliases"):
        load_world(bomb)
    huge = tmp_path / "huge.yaml"
    huge.write_text(yaml.safe_dump(variant(arena={"x": [0, 1e300], "y": [0, 1e300]})))
    with pytest.raises(WorldError, match="larger than 1000 m"):
        load_world(huge)
    crowded = variant(obstacles=[{"kind": "circle", "center": [1.5, 1.5], "radius": 0.01}] * 1001)
    with pytest.raises(WorldError, match="1001 is more than 1000"):
        parse_world(crowded)
    latin = tmp_path / "latin.yaml"
    latin.write_bytes(yaml.safe_dump(BASE).encode() + b"# caf\xe9\n")
    with pytest.raises(WorldError, match=r"latin\.yaml' is not UTF-8"):
        load_world(latin)
    big = tmp_path / "big.yaml"
    big.write_text(yaml.safe_dump(BASE) + "#" * (1 << 20))
    with pytest.raises(WorldError, match=r"big\.yaml' is over 1048576 bytes$"):
        load_world(big)


def test_a_world_file_is_read_only_as_a_regular_file(tmp_path: Path) -> None:
    """A link or a fifo named as a world (or in a run's saved config) is refused before it is opened for
    reading: a link could point at a file that is not ours, a fifo would block."""
    real = tmp_path / "real.yaml"
    real.write_text(yaml.safe_dump(BASE))
    load_world(real)
    (tmp_path / "link.yaml").symlink_to(real)
    with pytest.raises(WorldError, match=r"link\.yaml' is a link \(expected a regular file\)$"):
        load_world(tmp_path / "link.yaml")
    os.mkfifo(tmp_path / "fifo.yaml")
    with pytest.raises(WorldError, match=r"fifo\.yaml' is not a regular file$"):
        load_world(tmp_path / "fifo.yaml")


@pytest.mark.parametrize("name", ["first", "second", "third", "third_lab4m"])
def test_pictures_hold_every_wall_whole(name: str) -> None:
    from tb3rl.envs.render import frame_limits

    world = load_world(name)
    (x0, x1), (y0, y1) = frame_limits(world)
    points = [p for obstacle in world.obstacles for p in obstacle.vertices()]
    assert all(x0 < x < x1 and y0 < y < y1 for x, y in points)  # strictly inside: no wall on the frame's edge


@pytest.mark.parametrize(("gap", "reachable"), [(0.0, False), (0.15, False), (0.25, True)])
def test_a_test_goal_behind_walls_is_refused_unless_the_robot_fits_through(gap: float, reachable: bool) -> None:
    """A ring of walls around the goal: closed, no trial can succeed; with a gap wider than the robot
    (0.21 m across) the goal is reachable and the world is accepted; a narrower one does not let it through."""
    ring = [
        {"kind": "segment", "start": [1.8, 1.8], "end": [1.8, 2.9 - gap]},
        {"kind": "segment", "start": [1.8, 2.9], "end": [2.9, 2.9]},
        {"kind": "segment", "start": [2.9, 2.9], "end": [2.9, 1.8]},
        {"kind": "segment", "start": [2.9, 1.8], "end": [1.8, 1.8]},
    ]
    data = {
        "name": "ring",
        "arena": {"x": [-3.0, 3.0], "y": [-3.0, 3.0]},
        "start": {"x": 0.0, "y": 0.0},
        "goal_region": {"x": [-1.0, 1.0], "y": [-1.0, 1.0]},
        "test_goals": [[2.35, 2.35]],
        "obstacles": ring,
    }
    if reachable:
        assert parse_world(data).test_goals == ((2.35, 2.35),)
    else:
        with pytest.raises(WorldError, match=r"test_goals\[0\] .* cannot be reached from the start pose"):
            parse_world(data)
