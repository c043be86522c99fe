"""Train and evaluate: ``python launch/run.py algo=ddqn world=third seed=1..5 multirun``."""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from tb3rl.cli import launch, one_line_errors
from tb3rl.training.job import train_job


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
@one_line_errors
def main(cfg: DictConfig) -> float:
    """Returns the test success rate, so Hydra sweepers can optimise it."""
    return train_job(cfg)["success_rate"]


if __name__ == "__main__":
    launch(main, "config")
