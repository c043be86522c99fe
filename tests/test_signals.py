"""Ctrl-C and SIGTERM (what a cluster sends) stop training with one line, status 130 and a note in each
run's log saying where it stopped; the runs continue with resume=true."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tb3rl.cli import INTERRUPTED

from .helpers import TINY_RUN
from .test_pipeline import ROOT

LONG = [*TINY_RUN, "train.frames=200000"]  # far more than the test waits for


def _started(out: Path, pattern: str, count: int, deadline: float) -> list[Path]:
    """The runs' logs, once every one of them says its training began."""
    while time.monotonic() < deadline:
        logs = sorted(out.glob(pattern))
        if len(logs) == count and all("population trainer" in p.read_text() for p in logs):
            return logs
        time.sleep(0.2)
    pytest.fail("training did not start")


@pytest.mark.parametrize(
    ("how", "args", "runs"),
    [
        (signal.SIGINT, ["hydra.run.dir={out}/run"], 1),
        (signal.SIGTERM, ["world=first,second", "multirun", "hydra.sweep.dir={out}/sweep"], 2),  # two processes
    ],
    ids=["ctrl-c", "sigterm-sweep"],
)
def test_an_interrupted_training_is_one_line_and_its_runs_say_where_they_stopped(
    tmp_path: Path, how: signal.Signals, args: list[str], runs: int
) -> None:
    command = [sys.executable, str(ROOT / "launch" / "run.py"), *LONG, *(a.format(out=tmp_path) for a in args)]
    child = subprocess.Popen(
        command, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ)
    )
    try:
        logs = _started(tmp_path, "*/run.log" if runs == 1 else "sweep/*/run.log", runs, time.monotonic() + 120)
        time.sleep(1.0)
        child.send_signal(how)
        _, stderr = child.communicate(timeout=120)
    finally:
        child.kill()
    assert child.returncode == 130, stderr[-2000:]
    assert stderr.strip().splitlines()[-1] == INTERRUPTED and "Traceback" not in stderr, stderr[-2000:]
    for log in logs:
        last = log.read_text().strip().splitlines()[-1]
        assert "interrupted at episode" in last and "resume=true" in last, last
