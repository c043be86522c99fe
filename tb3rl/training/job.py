"""``train_job(cfg)``: one job of ``launch/run.py``, on the trainer its config selects.

``train.trainer=population`` (the default): a single run is a population of one, so a run alone
and the same seed inside a sweep's population give the same numbers; ``train.trainer=single``
(``tb3rl.population.trainer.unsupported_reason``) uses the TorchRL ``DQNLoss`` trainer of
``tb3rl.training.train``.
"""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig, open_dict

from tb3rl.population.trainer import train_population, unsupported_reason
from tb3rl.training.lifecycle import resolve_run_dir
from tb3rl.training.run_folder import hydra_job_files
from tb3rl.training.train import train


def train_job(cfg: DictConfig) -> dict[str, Any]:
    """Train, evaluate by the paper's protocol, write the run folder; the headline results."""
    files = hydra_job_files(cfg)  # before run_dir joins the config, as Hydra would have saved it
    if unsupported_reason(cfg) is not None:
        return train(cfg, files)
    with open_dict(cfg):
        cfg.run_dir = str(resolve_run_dir(cfg))
    return train_population([cfg], [files])[0]
