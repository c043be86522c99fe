"""A run folder is complete or resumable, never half-written, and has one writer at a time."""

from __future__ import annotations

import fcntl
import json
import logging
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from tb3rl.errors import UserInputError
from tb3rl.files import UnsafePathError, open_for_writing, read_json, refuse_links, write_text_atomic
from tb3rl.training.results_schema import results_problem

RESULTS_NAME = "results.json"  # written last: its presence means every other artefact is there
LOG_NAME = "run.log"  # Hydra's job log (conf/hydra/job_logging/tb3rl.yaml); the trainers add their own lines
HYDRA_DIR = ".hydra"
HYDRA_FILE_NAMES = ("config.yaml", "hydra.yaml", "overrides.yaml")  # the only files written there


class RunFolderError(UserInputError):
    """The run folder cannot be used as asked (another writer, or not a run to continue)."""


def note(run_dir: Path, message: str) -> None:
    """Print a line and append it, timestamped, to the run's log: the trainers run outside Hydra's
    logging (a population trains in its own process, after Hydra set up each job)."""
    print(message)
    stamp = time.strftime("%Y-%m-%d %H:%M:%S")
    with open_for_writing(run_dir / LOG_NAME, "a") as log:
        log.write(f"[{stamp}] {message}\n")


def note_interrupted(run_dir: Path, counters: dict[str, int]) -> None:
    """A run stopped by Ctrl-C or SIGTERM: where, in its log, and how to continue it."""
    note(
        run_dir,
        f"interrupted at episode {counters['episodes']} (frame {counters['frames']}); "
        f"continue from its last checkpoint with resume=true (the same run folder: {run_dir})",
    )


def write_json_atomic(path: Path, data: Any) -> None:
    """Temporary file, fsync, rename: a reader never sees a truncated file."""
    write_text_atomic(path, json.dumps(data, indent=1))


def read_results(run_dir: Path) -> dict[str, Any] | None:
    """The run's results, or None where there are none or they are unreadable or malformed (evaluate again)."""
    try:
        results = read_json(run_dir / RESULTS_NAME)
    except (FileNotFoundError, UserInputError):  # none, or a link, fifo, oversized or not JSON
        return None
    problem = results_problem(results)
    if problem is not None:
        note(run_dir, f"results.json is malformed ({problem}): evaluating again")
        return None
    return results


def hydra_job_files(cfg: Any) -> dict[str, str]:
    """The job's ``.hydra/`` files as Hydra's ``run_job`` writes them, for :func:`write_hydra_files`
    (``hydra.output_subdir: null`` in conf/: Hydra would write them before a job accepts its folder,
    through any link planted there); {} outside a Hydra job (a test composing its own config)."""
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    if not HydraConfig.initialized():
        return {}
    hydra_cfg = HydraConfig.instance().cfg
    return {
        "config.yaml": OmegaConf.to_yaml(cfg),
        "hydra.yaml": OmegaConf.to_yaml(hydra_cfg),
        "overrides.yaml": OmegaConf.to_yaml(hydra_cfg.hydra.overrides.task),
    }


def write_hydra_files(run_dir: Path, files: dict[str, str]) -> None:
    """The job's saved config, once the job has accepted its folder (a refused job leaves it as it was)."""
    if files:
        (run_dir / HYDRA_DIR).mkdir(exist_ok=True)
    for name in HYDRA_FILE_NAMES:
        if name in files:
            write_text_atomic(run_dir / HYDRA_DIR / name, files[name])


class RunLogHandler(logging.FileHandler):
    """Hydra's job log (conf/hydra/job_logging/tb3rl.yaml), opened at the first record and never through a
    link or into a fifo: such a ``run.log`` gets nothing, and the job then refuses the folder in one line."""

    def __init__(self, filename: str) -> None:
        super().__init__(filename, mode="a", encoding="utf-8", delay=True)

    def _open(self) -> IO[Any]:
        try:
            return open_for_writing(Path(self.baseFilename), "a")
        except (UnsafePathError, OSError):
            return open(os.devnull, "a")


@contextmanager
def exclusive(run_dir: Path) -> Iterator[None]:
    """Hold the folder's lock while writing to it; a second writer is refused in one line.

    An OS lock (fcntl.flock) rather than a marker file, so a killed run leaves no stale lock.
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    handle = open_for_writing(run_dir / ".lock", "a")
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunFolderError(
                f"run folder '{run_dir}' is in use by another run; wait for it or choose another"
            ) from None
        refuse_links(run_dir)
        yield
    finally:
        handle.close()
