"""``train_job(cfg)``: one job of ``launch/run.py``, trained as a population of one.

A run alone and the same seed inside a sweep's population give the same numbers
(tb3rl.population.trainer: a member does not depend on its mates).
"""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig, open_dict

from tb3rl.training.curriculum import train_runs
from tb3rl.training.lifecycle import resolve_run_dir
from tb3rl.training.run_folder import hydra_job_files


def train_job(cfg: DictConfig) -> dict[str, Any]:
    """Train, evaluate by the paper's protocol, write the run folder; the headline results."""
    files = hydra_job_files(cfg)  # before run_dir joins the config, as Hydra would have saved it
    with open_dict(cfg):
        cfg.run_dir = str(resolve_run_dir(cfg))
    return train_runs([cfg], [files])[0]
