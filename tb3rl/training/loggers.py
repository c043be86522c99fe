"""The run's logger: its CSV files, always (the report and ``resume`` read them), and where the
``logger`` group chooses, one more TorchRL logger given the same scalars under the same names."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from torchrl.record.loggers import Logger, get_logger
from torchrl.record.loggers.csv import CSVLogger

from tb3rl.training.run_folder import note


class RunLogger:
    """CSV plus the chosen logger (TorchRL has no logger that writes to several)."""

    def __init__(self, run_dir: Path, cfg: Any) -> None:
        """``cfg``: the ``logger`` node, already checked (tb3rl.config.check_run_config)."""
        self.run_dir = run_dir
        self.loggers: list[Logger] = [CSVLogger(exp_name="csv", log_dir=str(run_dir))]
        if cfg.backend != "csv":
            options = {f"{cfg.backend}_kwargs": dict(cfg.options)} if cfg.options else {}
            self.loggers.append(get_logger(cfg.backend, str(run_dir / cfg.backend), run_dir.name, **options))

    def note(self, message: str) -> None:
        """A line for the console and the run's ``run.log``."""
        note(self.run_dir, message)

    def log_scalar(self, name: str, value: float, step: int) -> None:
        for logger in self.loggers:
            logger.log_scalar(name, value, step=step)
