"""Evaluate a saved agent: ``python launch/evaluate.py checkpoint=<run>/checkpoint.pt world=third``."""

from __future__ import annotations

from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from tb3rl.cli import launch, one_line_errors
from tb3rl.training.evaluate import evaluate_checkpoint


@hydra.main(version_base="1.3", config_path="../conf", config_name="evaluate")
@one_line_errors
def main(cfg: DictConfig) -> float:
    out_dir = Path(cfg.out_dir) if cfg.out_dir else Path(HydraConfig.get().runtime.output_dir)
    return evaluate_checkpoint(cfg, out_dir)["eval"]["success_rate"]


if __name__ == "__main__":
    launch(main, "evaluate")
