"""The logger group: TensorBoard beside the CSV files, the same scalars under the same names."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from tb3rl.errors import ConfigError
from tb3rl.training.job import train_job

from .helpers import TINY_RUN, compose_run


def _csv_scalars(run: Path) -> dict[str, list[tuple[int, float]]]:
    scalars = {}
    for path in (run / "csv" / "scalars").rglob("*.csv"):
        name = path.relative_to(run / "csv" / "scalars").with_suffix("").as_posix()
        with path.open() as f:
            scalars[name] = [(int(row[0]), float(row[1])) for row in csv.reader(f)]
    return scalars


def test_tensorboard_gets_the_csv_files_scalars(tmp_path: Path) -> None:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run = tmp_path / "run"
    train_job(compose_run([*TINY_RUN, "logger=tensorboard"], run_dir=run))
    events = EventAccumulator(str(run / "tensorboard" / "run"))
    events.Reload()
    written = {tag: [(e.step, e.value) for e in events.Scalars(tag)] for tag in events.Tags()["scalars"]}
    expected = _csv_scalars(run)
    assert set(written) == set(expected) and "train/episode_reward" in written and "eval/success_rate" in written
    for tag, rows in expected.items():
        assert [s for s, _ in written[tag]] == [s for s, _ in rows], tag
        assert [v for _, v in written[tag]] == pytest.approx([v for _, v in rows], rel=1e-6), tag


def test_a_logger_that_is_not_installed_or_known_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"logger.backend: unknown 'neptune'"):
        train_job(compose_run([*TINY_RUN, "logger.backend=neptune"], run_dir=tmp_path / "run"))
