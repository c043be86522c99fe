"""Small hand-made worlds for geometry tests."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
import torch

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


TINY_RUN = [
    "train.episodes=null",
    "train.frames=300",
    "train.progress=false",
    "train.checkpoint_every_episodes=2",
    "train.log_every_frames=100",
    "replay_buffer.capacity=5000",
    "eval.trials_per_goal=2",
    "env.max_steps=60",
    "train.updates_per_frame=0.25",  # the update is a tiny run's largest cost; a fractional credit is saved too
]
"""Overrides that make a full run (train, checkpoint, evaluate, save) take a few seconds."""


def compose_run(overrides: list[str], run_dir: Any = None, config_name: str = "config") -> Any:
    """The real Hydra config with the given overrides, as ``launch/run.py`` would see it."""
    from tb3rl.config import compose_config

    extra = [f"run_dir={run_dir}"] if run_dir is not None else []
    return compose_config([*overrides, *extra], config_name)


def same_run(a: Path, b: Path) -> None:
    """Two run folders hold the same numbers (results.json and every CSV but the wall-clock rates)."""
    assert json.loads((a / "results.json").read_text()) == json.loads((b / "results.json").read_text())
    for csv in sorted((a / "csv" / "scalars").rglob("*.csv")):
        if csv.name not in ("steps_per_second.csv", "updates_per_second.csv"):
            assert csv.read_text() == (b / csv.relative_to(a)).read_text(), csv.name


@contextmanager
def killed_after_a_cut(monkeypatch: pytest.MonkeyPatch, where: str = "") -> Iterator[None]:
    """The training inside dies as a kill would, right after its first checkpoint that cuts an episode (the
    robots mid-way) in a run folder whose path holds ``where``; checkpoints are written as ever after."""
    from tb3rl.population.trainer import Population

    save = Population.save

    def save_then_die(self: Population, members: list) -> None:
        save(self, members)
        in_flight = torch.load(self.members[0].checkpoint_path, weights_only=True)["episodes_in_flight"]
        if where in str(self.members[0].run_dir) and (in_flight["step_count"] > 0).any():
            raise KeyboardInterrupt

    monkeypatch.setattr(Population, "save", save_then_die)
    try:
        with pytest.raises(KeyboardInterrupt):
            yield
    finally:
        monkeypatch.setattr(Population, "save", save)
