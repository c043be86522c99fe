"""The report on a tiny synthetic sweep: files exist and the table matches the runs' results.json."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tb3rl.analysis.figures import algo_colour
from tb3rl.analysis.report import write_report
from tb3rl.analysis.statistics import mean_ci, sign_test_p
from tb3rl.errors import UserInputError
from tb3rl.population import train_population

from .helpers import TINY_RUN, compose_run

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("sweep")
    cfgs = [
        compose_run(
            [*TINY_RUN, f"algo={algo}", "world=second", f"seed={seed}", "train.eval_every_episodes=2"],
            run_dir=root / f"{algo}_{seed}",
        )
        for algo in ("dqn", "ddqn")
        for seed in (1, 2)
    ]
    train_population(cfgs)  # one population, as a sweep trains them (a member is the run it is alone)
    return root


def test_report_files_and_numbers_match_results(sweep: Path, tmp_path: Path) -> None:
    report = write_report([sweep], tmp_path)
    names = ("table1.md", "table1.csv", "figure4_learning_curves.png", "figure5_trajectories.png")
    for name in ("report.md", *names, "success_along_training.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert "success_along_training.png" in (tmp_path / "report.md").read_text()
    rows = {(r["world"], r["algo"]): r for r in csv.DictReader((tmp_path / "table1.csv").open())}
    assert set(rows) == {("second", "dqn"), ("second", "ddqn")}
    for algo in ("dqn", "ddqn"):
        saved = [json.loads((sweep / f"{algo}_{s}" / "results.json").read_text()) for s in (1, 2)]
        results = [r["eval"] for r in saved]
        row = rows[("second", algo)]
        along = [np.mean([100 * e["success_rate"] for e in r["periodic_eval"]]) for r in saved]
        assert all(len(r["periodic_eval"]) >= 2 for r in saved)
        assert float(row["sr_along_training_mean"]) == pytest.approx(np.mean(along))
        assert float(row["sr_mean"]) == pytest.approx(np.mean([100 * r["success_rate"] for r in results]))
        assert float(row["et_all_mean"]) == pytest.approx(np.mean([r["time_mean_all"] for r in results]))
        assert float(row["et_std_all_mean"]) == pytest.approx(np.mean([r["time_std_all"] for r in results]))
        assert float(row["paper_sr"]) == 100.0
    assert len(report["statements"]) == 1 and "second" in report["statements"][0]
    assert "sign test" in (tmp_path / "report.md").read_text()
    assert "## Aggregate statistics" in (tmp_path / "report.md").read_text()
    aggregate = list(csv.DictReader((tmp_path / "aggregate.csv").open()))
    found = {(r["algo_or_pair"], r["statistic"]) for r in aggregate}
    assert found >= {("dqn", "iqm_sr"), ("ddqn", "iqm_sr"), ("ddqn>dqn", "p_improvement")}
    assert (tmp_path / "performance_profiles.png").stat().st_size > 0
    assert not (tmp_path / "variants.md").exists()  # DQN and DDQN only: no variant table
    _check_failures(sweep, tmp_path)


def test_report_launcher(sweep: Path, tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, str(ROOT / "launch" / "report.py"), str(sweep), "--out", str(tmp_path / "r")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "| second | ddqn |" in result.stdout
    missing = subprocess.run(
        [sys.executable, str(ROOT / "launch" / "report.py"), str(tmp_path / "nothing")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert missing.returncode == 2 and missing.stderr.startswith("error: report:")


def test_statistics_helpers() -> None:
    mean, half = mean_ci([1.0, 2.0, 3.0])
    assert mean == 2.0 and half == pytest.approx(4.303 / np.sqrt(3), rel=1e-4)  # t(0.975, 2) = 4.303 in tables
    assert mean_ci([5.0]) == (5.0, None)
    assert sign_test_p(5, 0) == pytest.approx(2 / 32)
    assert sign_test_p(0, 0) == 1.0
    with pytest.raises(UserInputError):
        write_report([Path("/nonexistent-sweep")], Path("/tmp/unused"))


def test_a_run_is_drawn_in_the_world_it_was_trained_in(tmp_path: Path) -> None:
    """Published third-world runs saved the first layout under the name `third`, since replaced."""
    import yaml

    from tb3rl.analysis.runs import Run
    from tb3rl.worlds import WORLD_DIR

    old_layout = yaml.safe_load((WORLD_DIR / "third_lab4m.yaml").read_text()) | {"name": "third"}
    (tmp_path / ".hydra").mkdir()
    (tmp_path / ".hydra" / "config.yaml").write_text(yaml.safe_dump({"world": old_layout, "seed": 1}))
    run = Run(tmp_path, {"world": "third", "algo": "dqn"})
    assert run.world().name == "third" and run.world().arena.x == (0.0, 4.1)
    assert Run(tmp_path / "elsewhere", {"world": "third", "algo": "dqn"}).world().arena.x == (0.0, 4.2)


def test_a_variant_is_scored_against_dqn_and_ddqn_with_its_episodes_to_solve(sweep: Path, tmp_path: Path) -> None:
    """A third algorithm in the run set gets variants.md: IQM, P(> DQN), P(> DDQN) and the episodes
    until the test protocol first reached 95 % (here set by hand in two copied runs)."""
    import shutil

    from tb3rl.analysis.statistics import probability_of_improvement

    root = tmp_path / "runs"
    shutil.copytree(sweep, root)
    for seed, (final, solved_at) in {1: (1.0, 4), 2: (0.9, None)}.items():
        folder = root / f"ddqn_soft_{seed}"
        shutil.copytree(root / f"dqn_{seed}", folder)
        results = json.loads((folder / "results.json").read_text())
        results["algo"], results["eval"]["success_rate"] = "ddqn_soft", final
        results["periodic_eval"] = [
            {"episode": episode, "success_rate": 0.97 if episode == solved_at else 0.5} for episode in (2, 4, 6)
        ]
        (folder / "results.json").write_text(json.dumps(results))
    report = write_report([root], tmp_path / "out")
    assert (tmp_path / "out" / "variants.md") in report["files"]
    assert "## Variants against DQN and DDQN" in (tmp_path / "out" / "report.md").read_text()
    rows = {(r["algo"], r["statistic"]): r for r in csv.DictReader((tmp_path / "out" / "variants.csv").open())}
    dqn = [100 * json.loads((sweep / f"dqn_{s}" / "results.json").read_text())["eval"]["success_rate"] for s in (1, 2)]
    expected = probability_of_improvement([100.0, 90.0], dqn)
    assert float(rows[("ddqn_soft", "p_over_dqn")]["point"]) == pytest.approx(expected)
    assert float(rows[("ddqn_soft", "episodes_to_solve")]["point"]) == 4.0  # one of the two runs got there
    assert "| second | ddqn_soft | 2 |" in (tmp_path / "out" / "variants.md").read_text()
    assert "1 of 2" in (tmp_path / "out" / "variants.md").read_text()
    assert ("dqn", "p_over_dqn") not in rows and ("dqn", "p_over_ddqn") in rows


def test_broken_copied_and_evaluation_folders_are_skipped_by_name(sweep: Path, tmp_path: Path) -> None:
    import shutil

    root = tmp_path / "runs"
    shutil.copytree(sweep, root)
    shutil.copytree(root / "dqn_1", root / "dqn_1_copy")  # the same run twice
    (root / "broken").mkdir()
    (root / "broken" / "results.json").write_text('{"algo": "dq')
    evaluation = json.loads((root / "dqn_2" / "results.json").read_text()) | {"trained_in": "second", "seed": 9}
    (root / "evaluation").mkdir()
    (root / "evaluation" / "results.json").write_text(json.dumps(evaluation))
    (root / "ddqn_2" / "csv/scalars/train/episode_reward.csv").write_text("1,2\nnot,a number\n")
    with pytest.warns(UserWarning) as caught:
        report = write_report([root], tmp_path / "out")
    messages = " ".join(str(w.message) for w in caught)
    assert "dqn_1_copy" in messages and "broken" in messages and "evaluation" in messages
    assert "episode_reward.csv is unreadable" in messages
    assert report["runs"] == 4


def test_runs_are_read_in_seed_order_whatever_their_folders_are_called(sweep: Path, tmp_path: Path) -> None:
    """The report resamples in the order runs.csv lists, as the summary does (seed 10's folder sorts first)."""
    import shutil

    from tb3rl.analysis.runs import find_runs

    for algo in ("dqn", "ddqn"):
        for seed, name in ((1, "seed=9x"), (2, "seed=10x")):  # folder order: seed 2 before seed 1
            shutil.copytree(sweep / f"{algo}_{seed}", tmp_path / "runs" / f"{algo}_{name}")
    order = [(r.key[1], r.results["seed"]) for r in find_runs([tmp_path / "runs"])]
    assert order == [("ddqn", 1), ("ddqn", 2), ("dqn", 1), ("dqn", 2)]
    write_report([tmp_path / "runs"], tmp_path / "renamed")
    write_report([sweep], tmp_path / "plain")
    for name in ("aggregate.csv", "runs.csv"):
        assert (tmp_path / "renamed" / name).read_text() == (tmp_path / "plain" / name).read_text(), name


def test_report_compares_each_cell_with_a_baseline(sweep: Path, tmp_path: Path) -> None:
    write_report([sweep], tmp_path / "a")
    runs_csv = tmp_path / "a" / "runs.csv"
    runs = list(csv.DictReader(runs_csv.open()))
    assert sorted((r["algo"], r["seed"]) for r in runs) == [("ddqn", "1"), ("ddqn", "2"), ("dqn", "1"), ("dqn", "2")]
    older = tmp_path / "older.csv"  # a report from before runs.csv kept the along-training SR
    older.write_text("".join(line.rsplit(",", 1)[0] + "\n" for line in runs_csv.read_text().splitlines()))
    for baseline in ([runs_csv], [sweep], [older]):  # a published runs.csv or the run folders: itself, p = 1
        report = write_report([sweep], tmp_path / "b", baseline)
        cells = list(csv.DictReader((tmp_path / "b" / "comparison.csv").open()))
        assert [(c["world"], c["algo"]) for c in cells] == [("second", "ddqn"), ("second", "dqn")]
        assert all(float(c["mann_whitney_p"]) == pytest.approx(1.0) for c in cells)
        assert "## Against the baseline" in (tmp_path / "b" / "report.md").read_text() and report["comparison"]
        # the same runs as the baseline: the same probability of improvement on both sides
        improvement = (tmp_path / "b" / "improvement.md").read_text().splitlines()
        final = next(line for line in improvement if "| final network |" in line).split("|")
        assert final[3] == final[5] and "[" in final[3]
        along = next(line for line in improvement if "| mean along training |" in line).split("|")
        assert along[5].strip() == ("-" if baseline == [older] else along[3].strip()) and "[" in along[3]
    mine = [float(r["sr"]) for r in runs if r["algo"] == "dqn"]
    assert max(mine) < 100  # a tiny run does not solve the world: a baseline of three perfect seeds is above both
    better = tmp_path / "better.csv"
    better.write_text("world,algo,seed,episodes,sr,et_all\n" + "".join(f"second,dqn,{s},9,100,10\n" for s in (1, 2, 3)))
    write_report([sweep], tmp_path / "c", [better])
    (cell,) = list(csv.DictReader((tmp_path / "c" / "comparison.csv").open()))
    assert cell["algo"] == "dqn" and float(cell["mann_whitney_p"]) == pytest.approx(0.2)  # exact: 2 of C(5, 2) orders
    (tmp_path / "bad.csv").write_text("name,value\nx,1\n")
    with pytest.raises(UserInputError, match=r"baseline .*bad\.csv.*runs\.csv"):
        write_report([sweep], tmp_path / "d", [tmp_path / "bad.csv"])


def test_a_sweeps_final_networks_evaluated_again_appear_beside_table_1(sweep: Path, tmp_path: Path) -> None:
    from tb3rl.analysis.runs import find_runs
    from tb3rl.training.evaluate import evaluate_runs

    greedy = compose_run(
        [f"runs={sweep}", "label=greedy", "eval.epsilon=0", "eval.trials_per_goal=1"], config_name="evaluate"
    )
    first = evaluate_runs(greedy)
    written = sorted(sweep.glob("*/evaluations/greedy/results.json"))
    assert len(first) == len(written) == 4 and all(r["eval"]["epsilon"] == 0 for r in first)
    stamps = [p.stat().st_mtime_ns for p in written]
    assert evaluate_runs(greedy) == first and [p.stat().st_mtime_ns for p in written] == stamps  # done: skipped
    assert len(find_runs([sweep])) == 4  # a run's evaluations are not runs
    write_report([sweep], tmp_path)
    table = (tmp_path / "evaluations.md").read_text()
    assert "| second | ddqn | greedy | 2 | 4 | 0.0 |" in table and "| second | dqn | greedy | 2 | 4 | 0.0 |" in table
    assert "## Other evaluations of the final networks" in (tmp_path / "report.md").read_text()
    both = compose_run([f"runs={sweep}", f"checkpoint={sweep}/x.pt"], config_name="evaluate")
    with pytest.raises(UserInputError, match="checkpoint and runs: give one"):
        evaluate_runs(both)


def test_a_collision_is_put_at_the_obstacle_it_ended_beside(tmp_path: Path) -> None:
    """Hand-made first-world run: one collision at the east wall, one timeout, two successes."""
    from tb3rl.analysis.failures import failed_trials, failure_rows
    from tb3rl.analysis.runs import find_runs
    from tb3rl.training.evaluate import summarise_trials

    outcomes = ["success", "collision", "timeout", "success"]
    trials = [{"goal_index": i, "outcome": o, "time": 10.0} for i, o in enumerate(outcomes)]
    goals = [[-1.5, 1.5], [-1.5, -1.5], [1.5, -1.5], [1.5, 1.5]]
    summary = {**summarise_trials(trials, goals), "epsilon": 0.1, "trials_per_goal": 1, "trial_outcomes": trials}
    counters = {"frames": 0, "episodes": 0, "updates": 0}
    results = {"world": "first", "algo": "dqn", "seed": 1, "counters": counters, "eval": summary}
    results |= {"final_train_success_rate_100": 0.0, "periodic_eval": []}
    (tmp_path / "results.json").write_text(json.dumps(results))
    ends = [[-1.5, 1.5], [1.75, -1.4], [-1.0, -1.0], [1.5, 1.5]]  # the east wall's inner face is at x = 1.85
    (tmp_path / "trajectories.json").write_text(json.dumps([[[0.0, 0.0], end] for end in ends]))
    runs = find_runs([tmp_path])
    collision, timeout = failed_trials(runs)
    assert (collision.goal, collision.outcome, collision.nearest_obstacle) == (2, "collision", "#3 box at (1.925, 0)")
    assert collision.clearance == pytest.approx(0.1)
    assert collision.distance_to_goal == pytest.approx(np.hypot(-1.5 - 1.75, -1.5 + 1.4))  # G2 (-1.5, -1.5)
    assert (timeout.goal, timeout.outcome) == (3, "timeout")
    rows = {row["goal"]: row for row in failure_rows(runs, [collision, timeout])}
    assert [rows[g]["failures"] for g in (1, 2, 3, 4)] == [0, 1, 1, 0]
    assert rows[2]["most_hit_obstacle"] == "#3 box at (1.925, 0)" and rows[3]["collisions"] == 0


def _check_failures(sweep: Path, tmp_path: Path) -> None:
    """failed_trials.csv lists exactly the runs' failing trials; failures.md has a row per cell and goal."""
    failed = list(csv.DictReader((tmp_path / "failed_trials.csv").open()))
    for algo in ("dqn", "ddqn"):
        for seed in (1, 2):
            outcomes = json.loads((sweep / f"{algo}_{seed}" / "results.json").read_text())["eval"]["trial_outcomes"]
            mine = [r for r in failed if (r["algo"], r["seed"]) == (algo, str(seed))]
            expected = [
                (i, t["goal_index"] + 1, t["outcome"]) for i, t in enumerate(outcomes) if t["outcome"] != "success"
            ]
            assert [(int(r["trial"]), int(r["goal"]), r["outcome"]) for r in mine] == expected
    table = (tmp_path / "failures.md").read_text()
    assert table.count("| second |") == 8  # 2 algorithms x 4 goals
    assert "## Where the failing trials end" in (tmp_path / "report.md").read_text()
    assert (tmp_path / "failures.png").stat().st_size > 0


def test_every_named_algorithm_has_its_own_colour_in_the_figures() -> None:
    """Matplotlib's default cycle gave a variant the colour DDQN has; a user's own algorithm gets a
    spare colour, the same one in every report."""
    named = sorted(p.stem for p in (Path(__file__).resolve().parents[1] / "conf" / "algo").glob("*.yaml"))
    colours = [algo_colour(algo) for algo in named]
    assert len(set(colours)) == len(named), dict(zip(named, colours, strict=True))
    assert algo_colour("my_variant") not in colours
    assert algo_colour("my_variant") == algo_colour("my_variant")
