"""A world from a YAML file outside the package, by path: run, evaluate and report read it back."""

from __future__ import annotations

import json
from pathlib import Path

from tb3rl.cli import rewrite_argv
from tb3rl.config import CONF_DIR

from .helpers import TINY_RUN
from .test_pipeline import run_launcher


def test_a_world_path_is_the_file_option_with_an_absolute_path(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert rewrite_argv(["world=mine.yaml", "seed=1"]) == [
        "world=file",
        f"world.path={tmp_path / 'mine.yaml'}",
        "seed=1",
    ]
    assert rewrite_argv(["world=first"]) == ["world=first"]


def test_a_world_file_trains_evaluates_and_reports_from_its_path(tmp_path: Path) -> None:
    text = (CONF_DIR / "world" / "second.yaml").read_text().replace("name: second", "name: mine")
    (tmp_path / "mine.yaml").write_text(text)
    run = tmp_path / "run"
    trained = run_launcher(["world=mine.yaml", *TINY_RUN, "eval.trials_per_goal=1", f"hydra.run.dir={run}"], tmp_path)
    assert trained.returncode == 0, trained.stderr
    assert json.loads((run / "results.json").read_text())["world"] == "mine"

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    evaluated = run_launcher(
        [f"checkpoint={run / 'checkpoint.pt'}", "eval.trials_per_goal=1", f"out_dir={tmp_path / 'ev'}"],
        elsewhere,
        script="evaluate.py",
    )
    assert evaluated.returncode == 0, evaluated.stderr
    results = json.loads((tmp_path / "ev" / "results.json").read_text())
    assert results["world"] == results["trained_in"] == "mine"

    reported = run_launcher([str(run), "--out", str(tmp_path / "report")], elsewhere, script="report.py")
    assert reported.returncode == 0, reported.stderr
    assert "| mine | ddqn |" in reported.stdout

    missing = run_launcher(["world=absent.yaml", *TINY_RUN], tmp_path)
    assert missing.returncode == 2
    assert missing.stderr.strip().splitlines() == [f"error: world file '{tmp_path / 'absent.yaml'}' does not exist"]
