"""A world from a YAML file outside the package, by path: run, evaluate and report read it back."""

from __future__ import annotations

import json
from pathlib import Path

from tb3rl.analysis.report import write_report
from tb3rl.cli import rewrite_argv
from tb3rl.config import CONF_DIR
from tb3rl.training.evaluate import evaluate_checkpoint

from .helpers import TINY_RUN, compose_run
from .test_pipeline import run_launcher


def test_a_world_path_is_the_file_option_with_an_absolute_path(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert rewrite_argv(["world=mine.yaml", "seed=1"]) == [
        "world=file",
        f"world.path={tmp_path / 'mine.yaml'}",
        "seed=1",
    ]
    assert rewrite_argv(["world=first"]) == ["world=first"]


def test_a_world_file_trains_evaluates_and_reports_from_its_path(tmp_path: Path, monkeypatch) -> None:
    text = (CONF_DIR / "world" / "second.yaml").read_text().replace("name: second", "name: mine")
    (tmp_path / "mine.yaml").write_text(text)
    run = tmp_path / "run"
    (tmp_path / "report").mkdir()
    trained = run_launcher(["world=mine.yaml", *TINY_RUN, "eval.trials_per_goal=1", f"hydra.run.dir={run}"], tmp_path)
    assert trained.returncode == 0, trained.stderr
    assert json.loads((run / "results.json").read_text())["world"] == "mine"
    assert "ddqn on mine (seed 0): SR" in (run / "run.log").read_text()  # the trainer's lines reach Hydra's log

    monkeypatch.chdir(tmp_path / "report")  # from another directory: nothing is found relative to the run
    evaluated = evaluate_checkpoint(
        compose_run([f"checkpoint={run / 'checkpoint.pt'}", "eval.trials_per_goal=1"], config_name="evaluate"),
        tmp_path / "ev",
    )
    assert evaluated["world"] == evaluated["trained_in"] == "mine"
    report = write_report([run], tmp_path / "report")
    assert "| mine | ddqn |" in (tmp_path / "report" / "table1.md").read_text() and report["runs"] == 1

    missing = run_launcher(["world=absent.yaml", *TINY_RUN], tmp_path)
    assert missing.returncode == 2
    assert missing.stderr.strip().splitlines() == [f"error: world file '{tmp_path / 'absent.yaml'}' does not exist"]
