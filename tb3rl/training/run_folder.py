"""A run folder is complete or resumable, never half-written, and has one writer at a time."""

from __future__ import annotations

import fcntl
import json
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tb3rl.errors import UserInputError

RESULTS_NAME = "results.json"  # written last: its presence means every other artefact is there
LOG_NAME = "run.log"  # Hydra's job log (hydra.job.name is "run"); the trainers add their own lines


class RunFolderError(UserInputError):
    """The run folder cannot be used as asked (another writer, or not a run to continue)."""


def note(run_dir: Path, message: str) -> None:
    """Print a line and append it, timestamped, to the run's log: the trainers run outside Hydra's
    logging (a population trains in its own process, after Hydra set up each job)."""
    print(message)
    stamp = time.strftime("%Y-%m-%d %H:%M:%S")
    with open(run_dir / LOG_NAME, "a") as log:
        log.write(f"[{stamp}] {message}\n")


def write_json_atomic(path: Path, data: Any) -> None:
    """Temporary file, fsync, rename: a reader never sees a truncated file."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w") as handle:
        handle.write(json.dumps(data, indent=1))
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def read_results(run_dir: Path) -> dict[str, Any] | None:
    """The run's results, or None where there are none or they are unreadable (evaluate again)."""
    try:
        return json.loads((run_dir / RESULTS_NAME).read_text())
    except (FileNotFoundError, json.JSONDecodeError, UnicodeDecodeError):
        return None


def saved_hydra_files(run_dir: Path) -> dict[str, str]:
    """The run's ``.hydra/*.yaml`` as text, for its checkpoint: Hydra rewrites them before a job
    starts, so a resume refused for a config mismatch puts the run's own back."""
    folder = run_dir / ".hydra"
    return {p.name: p.read_text() for p in sorted(folder.glob("*.yaml"))} if folder.is_dir() else {}


def restore_hydra_files(run_dir: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        (run_dir / ".hydra" / name).write_text(text)


@contextmanager
def exclusive(run_dir: Path) -> Iterator[None]:
    """Hold the folder's lock while writing to it; a second writer is refused in one line.

    An OS lock (fcntl.flock) rather than a marker file, so a killed run leaves no stale lock.
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    handle = open(run_dir / ".lock", "w")  # noqa: SIM115 (held open for the lock's lifetime)
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunFolderError(
                f"run folder '{run_dir}' is in use by another run; wait for it or choose another"
            ) from None
        yield
    finally:
        handle.close()
