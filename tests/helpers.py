"""Small hand-made worlds for geometry tests."""

from __future__ import annotations

from typing import Any

from tb3rl.worlds import World, parse_world

BACKENDS = ("torch", "pymunk")


def make_world(obstacles: list[dict[str, Any]], half: float = 10.0, **extra: Any) -> World:
    """An open square arena of side 2 * half centred on the origin, with the given obstacles."""
    data: dict[str, Any] = {
        "name": "test",
        "arena": {"x": [-half, half], "y": [-half, half]},
        "start": {"x": 0.0, "y": 0.0},
        "goal_region": {"x": [-1.0, 1.0], "y": [-1.0, 1.0]},
        "test_goals": [[0.0, -1.0]],
        "obstacles": obstacles,
    }
    data.update(extra)
    return parse_world(data)
