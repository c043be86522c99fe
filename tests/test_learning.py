"""Agents actually learn: DDQN on the first world reaches a clearly non-trivial test success rate.

Slow (a few minutes on 2 cores): left out of the default suite; run with ``make test-all``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tb3rl.training.job import train_job

from .helpers import compose_run


@pytest.mark.slow
def test_ddqn_learns_the_first_world(tmp_path: Path) -> None:
    metrics = train_job(
        compose_run(
            [
                "algo=ddqn",
                "world=first",
                "seed=0",
                "train.episodes=200",
                "train.progress=false",
                "train.checkpoint_every_episodes=0",
            ],
            run_dir=tmp_path,
        )
    )
    # an untrained agent times out every trial (0 %); the paper reports 100 %
    assert metrics["success_rate"] >= 0.6
