"""Table 1 and Figures 4-5 of the paper from any set of run folders, next to the published numbers.

Each run folder holds ``results.json`` (the test protocol), ``trajectories.json`` and the CSV
scalars; runs are grouped by (world, algorithm), one run per seed.
"""

from __future__ import annotations

import csv
import functools
import json
import math
import warnings
import zlib
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy import stats

from tb3rl import statistics
from tb3rl.envs.render import draw_world, save_with_outcome_legend, world_grid
from tb3rl.errors import UserInputError
from tb3rl.failures import FAILURES_FIGURE, write_failures
from tb3rl.statistics import interval_text
from tb3rl.training.plots import default_window, moving_average, read_scalar_csv
from tb3rl.training.results_schema import results_problem
from tb3rl.variants import has_variants, variant_rows, write_variants
from tb3rl.worlds import World, load_world, world_from_config, world_rank

# The paper's Table 1 (ET in Gazebo seconds, mean +- std over 100 trials; SR in %), paper-facts section 3.
PAPER_TABLE = {
    ("first", "dqn"): (16.02, 1.67, 100.0),
    ("first", "ddqn"): (15.72, 1.06, 100.0),
    ("second", "dqn"): (17.13, 0.28, 100.0),
    ("second", "ddqn"): (17.39, 1.15, 100.0),
    ("third", "dqn"): (26.05, 6.94, 89.0),
    ("third", "ddqn"): (25.60, 7.73, 97.0),
}
# both layouts of the unpublished third world stand for the paper's third (conf/world/third*.yaml)
PAPER_TABLE.update({("third_lab4m", algo): PAPER_TABLE[("third", algo)] for algo in ("dqn", "ddqn")})
# every named algorithm (conf/algo/) its own colour in every figure: matplotlib's default cycle
# repeats the colours DQN and DDQN have here
ALGO_COLOURS = {
    "dqn": "tab:blue",
    "ddqn": "tab:orange",
    "ddqn_soft": "tab:green",
    "ddqn_huber": "tab:red",
    "ddqn_dueling_per": "tab:purple",
    "c51": "tab:brown",
    "rainbow": "tab:cyan",
}
SPARE_COLOURS = ("tab:pink", "tab:gray", "tab:olive")


def algo_colour(algo: str) -> str:
    """A named algorithm's own colour; a user's own one a spare colour picked by its name (stable
    across reports; two such names may share one)."""
    return ALGO_COLOURS.get(algo) or SPARE_COLOURS[zlib.crc32(algo.encode()) % len(SPARE_COLOURS)]


@dataclass
class Run:
    path: Path
    results: dict[str, Any]

    @property
    def key(self) -> tuple[str, str]:
        return self.results["world"], self.results["algo"]

    @functools.cached_property
    def saved_config(self) -> dict[str, Any]:
        """The run's saved ``.hydra/config.yaml`` ({} for a copied run without it), read once."""
        saved = self.path / ".hydra" / "config.yaml"
        return (yaml.safe_load(saved.read_text()) or {}) if saved.is_file() else {}

    def world(self) -> World:
        """The world this run was trained in, from its saved config (a built-in's file may have
        changed since: the published third-world runs predate its current layout)."""
        node = self.saved_config.get("world")
        if isinstance(node, dict):
            return world_from_config(node, source=str(self.path / ".hydra" / "config.yaml"))
        return load_world(self.results["world"])

    def evaluations(self) -> dict[str, dict[str, Any]]:
        """Its final network's other evaluations (``launch/evaluate.py runs=... label=...``), by label."""
        found = {}
        for path in sorted((self.path / EVALUATIONS).glob("*/results.json")):
            results = _readable_results(path)
            if results is not None:
                found[path.parent.name] = results
        return found

    def goal_radius(self) -> float | None:
        """The goal threshold it was trained and tested with (drawn to scale), if saved."""
        radius = (self.saved_config.get("env") or {}).get("goal_radius")
        return float(radius) if isinstance(radius, int | float) else None


EVALUATIONS = "evaluations"  # <run>/evaluations/<label>/: launch/evaluate.py runs=<sweep> label=<label>


def find_runs(paths: list[Path]) -> list[Run]:
    """Every training run folder (one holding results.json) under the given folders.

    Skipped with a warning that names the folder: an unreadable results.json, an evaluation of a
    saved agent (``launch/evaluate.py`` output), and a second folder with the same world, algorithm
    and seed (a copied run would count twice).
    """
    runs: list[Run] = []
    seen: dict[tuple[str, str, Any], Path] = {}
    for root in paths:
        if not root.exists():
            raise UserInputError(f"report: '{root}' does not exist")
        found = [root / "results.json"] if (root / "results.json").is_file() else sorted(root.rglob("results.json"))
        for path in found:
            if path.parent.parent.name == EVALUATIONS:  # a run's own evaluations: read with the run
                continue
            results = _readable_results(path)
            if results is None:
                continue
            if "trained_in" in results:
                warnings.warn(
                    f"report: skipping {path.parent}: an evaluation of a saved agent, not a training run", stacklevel=2
                )
                continue
            key = (results["world"], results["algo"], results["seed"])
            if key in seen:
                warnings.warn(
                    f"report: skipping {path.parent}: the same world, algo and seed as {seen[key]}", stacklevel=2
                )
                continue
            seen[key] = path.parent
            runs.append(Run(path.parent, results))
    if not runs:
        raise UserInputError(f"report: no results.json under {', '.join(map(str, paths))}")
    return runs


def _readable_results(path: Path) -> dict[str, Any] | None:
    """The file's results if they pass the schema (tb3rl.training.results_schema), else a warning naming it."""
    try:
        results = json.loads(path.read_text())
        reason = results_problem(results)
    except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as error:
        results, reason = None, f"not JSON: {type(error).__name__}"
    if reason is None:
        return results
    warnings.warn(f"report: skipping {path}: unreadable results ({reason})", stacklevel=2)
    return None


def mean_ci(values: list[float]) -> tuple[float, float | None]:
    """Mean and the half-width of its 95 % Student-t confidence interval (None for a single value)."""
    n = len(values)
    mean = float(np.mean(values))
    if n < 2:
        return mean, None
    return mean, float(stats.t.ppf(0.975, n - 1)) * float(np.std(values, ddof=1)) / math.sqrt(n)


def sign_test_p(wins: int, losses: int) -> float:
    """Two-sided exact sign test (ties dropped): a binomial test of the wins at one half."""
    if wins + losses == 0:
        return 1.0
    return float(stats.binomtest(wins, wins + losses, 0.5).pvalue)


def mean_text(mean: float | None, half: float | None, digits: int = 2) -> str:
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "-"
    return f"{mean:.{digits}f}" + (f" +- {half:.{digits}f}" if half is not None else "")


def summarise(runs: list[Run]) -> list[dict[str, Any]]:
    """One row per (world, algorithm): seed-level means with 95 % CIs and the paper's numbers."""
    groups: dict[tuple[str, str], list[Run]] = defaultdict(list)
    for run in runs:
        groups[run.key].append(run)
    rows = []
    for (world, algo), members in sorted(groups.items(), key=lambda kv: (world_rank(kv[0][0]), kv[0][1])):
        members.sort(key=lambda r: r.results["seed"])
        ev = [m.results["eval"] for m in members]
        sr = [100 * e["success_rate"] for e in ev]
        et_all = [e["time_mean_all"] for e in ev]
        et_std = [e["time_std_all"] for e in ev]
        et_success = [e["time_mean_success"] for e in ev if e["time_mean_success"] is not None]
        # a run's mean over its periodic test-protocol evaluations: less tied to where training
        # stopped than the final network's SR (the paper reports only the final network)
        along = [
            100 * float(np.mean([e["success_rate"] for e in m.results["periodic_eval"]]))
            for m in members
            if m.results.get("periodic_eval")
        ]
        paper = PAPER_TABLE.get((world, algo))
        rows.append(
            {
                "world": world,
                "algo": algo,
                "seeds": [m.results["seed"] for m in members],
                "episodes": [m.results["counters"]["episodes"] for m in members],
                "sr": mean_ci(sr),
                "et_all": mean_ci(et_all),
                "et_std_all": float(np.mean(et_std)),
                "et_success": mean_ci(et_success) if et_success else (None, None),
                "sr_along_training": mean_ci(along) if along else (None, None),
                "per_seed_sr": sr,
                "per_seed_et_all": et_all,
                "per_goal_sr": [
                    float(np.mean([100 * e["per_goal"][g]["success_rate"] for e in ev]))
                    for g in range(len(ev[0]["per_goal"]))
                ],
                "paper": paper,
            }
        )
    return rows


TABLE1_HEADER = [
    "world",
    "algorithm",
    "seeds",
    "train episodes",
    "ET all trials (s)",
    "mean per-seed ET std (s)",
    "ET successes (s)",
    "SR (%)",
    "SR per goal (%)",
    "SR along training (%)",
    "paper ET (s)",
    "paper SR (%)",
]


def table1_cells(row: dict[str, Any]) -> list[str]:
    """One Markdown row of Table 1, in TABLE1_HEADER's order."""
    paper = row["paper"]
    return [
        row["world"],
        row["algo"],
        str(len(row["seeds"])),
        "/".join(str(e) for e in sorted(set(row["episodes"]))),
        mean_text(*row["et_all"]),
        f"{row['et_std_all']:.2f}",
        mean_text(*row["et_success"]),
        mean_text(*row["sr"], digits=1),
        " / ".join(f"{v:.0f}" for v in row["per_goal_sr"]),
        mean_text(*row["sr_along_training"], digits=1),
        f"{paper[0]:.2f} +- {paper[1]:.2f}" if paper else "-",
        f"{paper[2]:.0f}" if paper else "-",
    ]


def table1_csv_row(row: dict[str, Any]) -> dict[str, Any]:
    """One row of table1.csv: the numbers of table1_cells, unformatted."""
    paper = row["paper"]
    return {
        "world": row["world"],
        "algo": row["algo"],
        "seeds": len(row["seeds"]),
        "et_all_mean": row["et_all"][0],
        "et_all_ci95": row["et_all"][1],
        "et_std_all_mean": row["et_std_all"],
        "et_success_mean": row["et_success"][0],
        "et_success_ci95": row["et_success"][1],
        "sr_mean": row["sr"][0],
        "sr_ci95": row["sr"][1],
        "sr_along_training_mean": row["sr_along_training"][0],
        "sr_along_training_ci95": row["sr_along_training"][1],
        "paper_et_mean": paper[0] if paper else None,
        "paper_et_std": paper[1] if paper else None,
        "paper_sr": paper[2] if paper else None,
    }


def write_tables(rows: list[dict[str, Any]], out_dir: Path) -> tuple[Path, Path]:
    """table1.md (with how to read it) and table1.csv from the per-cell rows."""
    lines = ["| " + " | ".join(TABLE1_HEADER) + " |", "|" + "---|" * len(TABLE1_HEADER)]
    lines += ["| " + " | ".join(table1_cells(row)) + " |" for row in rows]
    markdown = out_dir / "table1.md"
    markdown.write_text(
        "ET: episode time in simulated seconds, mean over seeds of each seed's mean over all 100 trials "
        "(failures included, the paper's convention) +- 95 % t-interval over seeds; SR likewise. "
        "SR along training: each seed's mean over its test-protocol evaluations during training "
        "(train.eval_every_episodes), then over seeds. The paper's ET is Gazebo wall-clock of one model.\n\n"
        + "\n".join(lines)
        + "\n"
    )
    csv_rows = [table1_csv_row(row) for row in rows]
    table_csv = out_dir / "table1.csv"
    with table_csv.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(csv_rows[0]))
        writer.writeheader()
        writer.writerows(csv_rows)
    return markdown, table_csv


def compare_algorithms(rows: list[dict[str, Any]], runs: list[Run]) -> list[str]:
    """Paired by seed: DDQN minus DQN in SR and ET, with a t-interval and an exact sign test."""
    by_key = {(r.results["world"], r.results["algo"], r.results["seed"]): r.results["eval"] for r in runs}
    statements = []
    for world in sorted({row["world"] for row in rows}, key=world_rank):
        seeds = sorted(s for (w, a, s) in by_key if w == world and a == "ddqn" and (w, "dqn", s) in by_key)
        if not seeds:
            continue
        sr_diff = [
            100 * (by_key[(world, "ddqn", s)]["success_rate"] - by_key[(world, "dqn", s)]["success_rate"])
            for s in seeds
        ]
        et_diff = [
            by_key[(world, "ddqn", s)]["time_mean_all"] - by_key[(world, "dqn", s)]["time_mean_all"] for s in seeds
        ]
        wins = sum(d > 0 for d in sr_diff)
        losses = sum(d < 0 for d in sr_diff)
        sr_mean, sr_half = mean_ci(sr_diff)
        et_mean, et_half = mean_ci(et_diff)
        significant = sr_half is not None and (sr_mean - sr_half > 0 or sr_mean + sr_half < 0)
        if significant:
            verdict = "DDQN beats DQN" if sr_mean > 0 else "DQN beats DDQN"
        else:
            verdict = "no significant difference in SR between DDQN and DQN"
        interval = "95 % t-interval over seeds" if sr_half is not None else "one seed: no interval"
        statements.append(
            f"- **{world}**: {verdict} ({len(seeds)} paired seed{'s' if len(seeds) != 1 else ''}). "
            f"SR difference (DDQN - DQN) {mean_text(sr_mean, sr_half, 1)} points ({interval}); DDQN higher on "
            f"{wins}, lower on {losses} seeds (exact two-sided sign test p = {sign_test_p(wins, losses):.3f}); "
            f"ET difference {mean_text(et_mean, et_half)} s."
        )
    return statements


RUNS_CSV_FIELDS = ("world", "algo", "seed", "episodes", "sr", "et_all")
# every arrangement of up to 10 + 10 seeds (184,756): an exact p-value, ties (SR 100 %) included,
# where the default normal approximation is poor for a handful of seeds
EXACT_PERMUTATIONS = stats.PermutationMethod(n_resamples=200_000)


def write_runs_csv(runs: list[Run], out_dir: Path) -> Path:
    """runs.csv: one row per run (SR in %, ET over all trials), what a later report compares with."""
    path = out_dir / "runs.csv"
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(RUNS_CSV_FIELDS)
        for run in sorted(runs, key=lambda r: (world_rank(r.key[0]), r.key[1], r.results["seed"])):
            ev = run.results["eval"]
            world, algo = run.key
            row = (world, algo, run.results["seed"], run.results["counters"]["episodes"])
            writer.writerow([*row, 100 * ev["success_rate"], ev["time_mean_all"]])
    return path


def write_evaluations(runs: list[Run], out_dir: Path) -> Path | None:
    """evaluations.md/.csv: each cell's SR under every other evaluation of its final networks
    (greedy, more trials, ...), mean and 95 % t-interval over seeds; None when there are none."""
    cells: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for run in runs:
        for label, results in run.evaluations().items():
            cells[(*run.key, label)].append(results["eval"])
    if not cells:
        return None
    header = ["world", "algo", "evaluation", "seeds", "trials", "epsilon", "SR (%)", "ET all trials (s)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    with (out_dir / "evaluations.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["world", "algo", "evaluation", "seeds", "trials", "epsilon", "sr_mean", "sr_ci95", "et_mean"])
        for (world, algo, label), evals in sorted(cells.items(), key=lambda c: (world_rank(c[0][0]), c[0][1:])):
            sr, sr_half = mean_ci([100 * e["success_rate"] for e in evals])
            et = float(np.mean([e["time_mean_all"] for e in evals]))
            shape = (len(evals), evals[0]["trials"], evals[0]["epsilon"])
            writer.writerow([world, algo, label, *shape, sr, sr_half, et])
            cells_text = [world, algo, label, *map(str, shape), mean_text(sr, sr_half, 1), f"{et:.2f}"]
            lines.append("| " + " | ".join(cells_text) + " |")
    path = out_dir / "evaluations.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def cell_values(rows: list[dict[str, Any]]) -> dict[tuple[str, str], dict[str, list[float]]]:
    """(world, algo) -> the seeds and their SR, ET and training episodes in a summarised run set."""
    return {
        (r["world"], r["algo"]): {
            "seed": r["seeds"],
            "sr": r["per_seed_sr"],
            "et": r["per_seed_et_all"],
            "episodes": r["episodes"],
        }
        for r in rows
    }


def read_runs_csv(path: Path, role: str = "baseline") -> dict[tuple[str, str], dict[str, list[float]]]:
    """A published run set's runs.csv (see write_runs_csv) as cell_values gives it; ``role`` names it
    in the error (the report's baseline, a summary's set)."""
    cells: dict[tuple[str, str], dict[str, list[float]]] = defaultdict(
        lambda: {"seed": [], "sr": [], "et": [], "episodes": []}
    )
    try:
        with path.open(newline="") as handle:
            for line, row in enumerate(csv.DictReader(handle), start=2):
                sr, et = float(row["sr"]), float(row["et_all"])
                if not (0 <= sr <= 100 and 0 <= et < math.inf):
                    raise ValueError(f"line {line}: sr {row['sr']} (expected 0-100), et_all {row['et_all']} (>= 0)")
                cell = cells[(row["world"], row["algo"])]
                cell["sr"].append(sr)
                cell["et"].append(et)
                cell["seed"].append(int(row["seed"]))
                cell["episodes"].append(int(row["episodes"]))
    except (OSError, KeyError, ValueError, UnicodeDecodeError) as error:
        expected = f"expected a runs.csv with columns {list(RUNS_CSV_FIELDS)}"
        raise UserInputError(f"{role} '{path}': {expected} ({error})") from None
    return dict(cells)


def compare_run_sets(
    mine: dict[tuple[str, str], dict[str, list[float]]], theirs: dict[tuple[str, str], dict[str, list[float]]]
) -> list[dict[str, Any]]:
    """Per (world, algorithm) cell in both sets: this set's per-seed SR against the baseline's, with a
    two-sided Mann-Whitney U test by permutation (seeds are the unit: a run's trials are not independent draws)."""
    cells = []
    for (world, algo), values in sorted(mine.items(), key=lambda kv: (world_rank(kv[0][0]), kv[0][1])):
        other = theirs.get((world, algo))
        if other is None:
            continue
        same = sorted(values["sr"]) == sorted(other["sr"]) and len(set(values["sr"])) == 1
        test = None if same else stats.mannwhitneyu(values["sr"], other["sr"], method=EXACT_PERMUTATIONS)
        cells.append(
            {
                "world": world,
                "algo": algo,
                "sr": mean_ci(values["sr"]),
                "baseline_sr": mean_ci(other["sr"]),
                "et_all": mean_ci(values["et"]),
                "baseline_et_all": mean_ci(other["et"]),
                "seeds": len(values["sr"]),
                "baseline_seeds": len(other["sr"]),
                "mann_whitney_p": 1.0 if test is None else float(test.pvalue),
            }
        )
    return cells


def csv_scores(cells: dict[tuple[str, str], dict[str, list[float]]]) -> Scores:
    """The scores of a run set read from runs.csv: final SR only (it keeps no along-training scores)."""
    return {"final": {key: cell["sr"] for key, cell in cells.items()}, "along": {}}


def load_baseline(paths: list[Path]) -> tuple[dict[tuple[str, str], dict[str, list[float]]], Scores]:
    """A baseline's cells and scores: from its run folders, or from a published runs.csv (a run set
    whose folders are not kept; final SR only, no along-training scores)."""
    if len(paths) == 1 and paths[0].suffix == ".csv":
        cells = read_runs_csv(paths[0])
        return cells, csv_scores(cells)
    runs = find_runs(paths)
    return cell_values(summarise(runs)), run_scores(runs)


def write_comparison(cells: list[dict[str, Any]], out_dir: Path, baseline_name: str = "baseline") -> Path:
    """comparison.md and comparison.csv: this run set's cells beside the baseline's."""
    lines = [
        f"| world | algo | SR (%) here | SR (%) {baseline_name} | ET all (s) here | ET all (s) {baseline_name} "
        "| Mann-Whitney p (SR) |",
        "|---|---|---|---|---|---|---|",
    ]
    with open(out_dir / "comparison.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "world",
                "algo",
                "seeds",
                "sr_mean",
                "sr_ci95",
                "baseline_seeds",
                "baseline_sr_mean",
                "baseline_sr_ci95",
                "et_all_mean",
                "baseline_et_all_mean",
                "mann_whitney_p",
            ]
        )
        for c in cells:
            lines.append(
                f"| {c['world']} | {c['algo']} | {mean_text(*c['sr'], 1)} ({_seeds(c['seeds'])}) "
                f"| {mean_text(*c['baseline_sr'], 1)} ({_seeds(c['baseline_seeds'])}) | {mean_text(*c['et_all'])} "
                f"| {mean_text(*c['baseline_et_all'])} | {c['mann_whitney_p']:.3f} |"
            )
            writer.writerow(
                [
                    c["world"],
                    c["algo"],
                    c["seeds"],
                    *c["sr"],
                    c["baseline_seeds"],
                    *c["baseline_sr"],
                    c["et_all"][0],
                    c["baseline_et_all"][0],
                    c["mann_whitney_p"],
                ]
            )
    path = out_dir / "comparison.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _along(run: Run) -> float | None:
    """A run's mean test-protocol SR over its periodic evaluations (%), None without any."""
    periodic = run.results.get("periodic_eval")
    return 100 * float(np.mean([e["success_rate"] for e in periodic])) if periodic else None


Scores = dict[str, dict[tuple[str, str], list[float]]]  # "final" / "along" -> (world, algo) -> per-run SR (%)


def run_scores(runs: list[Run]) -> Scores:
    """Each run's final-network SR and its mean SR along training (where it has periodic evaluations)."""
    scores: Scores = {"final": defaultdict(list), "along": defaultdict(list)}
    for run in runs:
        scores["final"][run.key].append(100 * run.results["eval"]["success_rate"])
        along = _along(run)
        if along is not None:
            scores["along"][run.key].append(along)
    return scores


def aggregate_statistics(scores: Scores) -> list[dict[str, Any]]:
    """Per world and over all worlds: each algorithm's IQM of SR, and the probability that DDQN
    improves on DQN, for final and along-training scores, with stratified bootstrap intervals."""
    worlds = sorted({key[0] for key in scores["final"]}, key=world_rank)
    rows = []
    for label, group in [(w, [w]) for w in worlds] + ([("all worlds", worlds)] if len(worlds) > 1 else []):
        for kind in ("final", "along"):
            cell = scores.get(kind, {})
            row: dict[str, Any] = {"worlds": label, "score": kind}
            for algo in ("dqn", "ddqn"):
                strata = [cell[(w, algo)] for w in group if cell.get((w, algo))]
                row[f"iqm_{algo}"] = statistics.iqm_interval(strata) if len(strata) == len(group) else None
            both = [w for w in group if cell.get((w, "dqn")) and cell.get((w, "ddqn"))]
            row["p_ddqn_better"] = (
                statistics.improvement_interval([cell[(w, "ddqn")] for w in both], [cell[(w, "dqn")] for w in both])
                if both and len(both) == len(group)
                else None
            )
            if row["p_ddqn_better"] is not None or any(row[f"iqm_{a}"] for a in ("dqn", "ddqn")):
                rows.append(row)
    return rows


def write_improvement_comparison(mine: list[dict[str, Any]], theirs: list[dict[str, Any]], out_dir: Path) -> Path:
    """improvement.md: P(DDQN > DQN) per world here and in the baseline (another threshold set,
    trainer or seed range), final and along training, each with its verdict."""

    def table(rows: list[dict[str, Any]]) -> dict[tuple[str, str], Any]:
        return {(r["worlds"], r["score"]): r["p_ddqn_better"] for r in rows}

    here, there = table(mine), table(theirs)
    lines = [
        "| worlds | score | P(DDQN > DQN) here | what it says | P(DDQN > DQN) baseline | what it says |",
        "|---|---|---|---|---|---|",
    ]
    for worlds, score in here:
        other = there.get((worlds, score))
        name = "final network" if score == "final" else "mean along training"
        mine = here[(worlds, score)]
        lines.append(
            f"| {worlds} | {name} | {interval_text(mine, 2)} | {improvement_verdict(mine)} "
            f"| {interval_text(other, 2)} | {improvement_verdict(other)} |"
        )
    path = out_dir / "improvement.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def improvement_verdict(interval: statistics.Interval | None) -> str:
    if interval is None:
        return "-"
    _, low, high = interval
    if low > 0.5:
        return "DDQN better"
    if high < 0.5:
        return "DQN better"
    return "cannot tell (the interval holds 0.5)"


def write_aggregate(rows: list[dict[str, Any]], out_dir: Path) -> Path:
    """aggregate.md and aggregate.csv: IQM and probability of improvement with 95 % intervals."""
    lines = [
        "| worlds | score | IQM SR DQN (%) | IQM SR DDQN (%) | P(DDQN > DQN) | what it says |",
        "|---|---|---|---|---|---|",
    ]
    with open(out_dir / "aggregate.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["worlds", "score", "algo_or_pair", "statistic", "point", "ci95_low", "ci95_high"])
        for row in rows:
            score = "final network" if row["score"] == "final" else "mean along training"
            lines.append(
                f"| {row['worlds']} | {score} | {interval_text(row['iqm_dqn'])} | {interval_text(row['iqm_ddqn'])} "
                f"| {interval_text(row['p_ddqn_better'], 2)} | {improvement_verdict(row['p_ddqn_better'])} |"
            )
            for name, statistic in (("dqn", "iqm_sr"), ("ddqn", "iqm_sr"), ("ddqn>dqn", "p_improvement")):
                value = row["p_ddqn_better"] if statistic == "p_improvement" else row[f"iqm_{name}"]
                if value is not None:
                    writer.writerow([row["worlds"], row["score"], name, statistic, *value])
    path = out_dir / "aggregate.md"
    path.write_text(
        "Interquartile mean (IQM) of the runs' success rates and the probability that a DDQN run beats a "
        "DQN run (ties count half; averaged over worlds for 'all worlds'), each with a 95 % stratified "
        f"bootstrap interval ({statistics.BOOTSTRAP_RESAMPLES} resamples of each world's runs; Agarwal et "
        "al., NeurIPS 2021). 'Mean along training' scores a run by its mean over the periodic test-protocol "
        "evaluations instead of its final network.\n\n" + "\n".join(lines) + "\n"
    )
    return path


def plot_performance_profiles(runs: list[Run], out_path: Path) -> Path:
    """Per world: the fraction of runs (final networks) whose SR is at least each threshold."""
    thresholds = np.linspace(0, 100, 201)
    fig, panels = _panels_per_world(runs)
    for ax, world in panels:
        for algo in sorted({r.results["algo"] for r in runs if r.results["world"] == world}):
            scores = [100 * r.results["eval"]["success_rate"] for r in runs if r.key == (world, algo)]
            profile = statistics.performance_profile(scores, thresholds)
            ax.step(thresholds, profile, where="post", color=algo_colour(algo), label=f"{algo} ({_seeds(len(scores))})")
        _style_panel(ax, world, "success rate threshold (%)", "fraction of runs at or above it", (-0.02, 1.02))
        ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(out_path)
    return out_path


def _style_panel(ax: Any, world: str, xlabel: str, ylabel: str, ylim: tuple[float, float]) -> None:
    ax.set_title(f"{world} world")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_ylim(*ylim)
    ax.grid(alpha=0.3)


def _seeds(count: int) -> str:
    return f"{count} seed{'s' if count != 1 else ''}"


def _panels_per_world(runs: list[Run]) -> tuple[Figure, list[tuple[Any, str]]]:
    """A figure with one panel per world in the runs, in the paper's order."""
    worlds = sorted({r.results["world"] for r in runs}, key=world_rank)
    fig = Figure(figsize=(4.2 * len(worlds), 3.4), dpi=120)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(worlds), squeeze=False)[0]
    return fig, list(zip(axes, worlds, strict=True))


def _rewards(run: Run) -> np.ndarray:
    """A run's episode rewards; a broken CSV is skipped with a warning naming it (the table still counts the run)."""
    path = run.path / "csv" / "scalars" / "train" / "episode_reward.csv"
    try:
        return read_scalar_csv(path)[1]
    except ValueError as error:
        warnings.warn(
            f"report: {path} is unreadable ({str(error).splitlines()[0]}); left out of Figure 4", stacklevel=2
        )
        return np.zeros(0)


def plot_learning_curves(runs: list[Run], out_path: Path) -> Path:
    """Figure 4: moving average of episode reward per world, mean over seeds with a min-max band."""
    fig, panels = _panels_per_world(runs)
    for ax, world in panels:
        for algo in sorted({r.results["algo"] for r in runs if r.results["world"] == world}):
            curves = []
            for run in runs:
                if run.key == (world, algo):
                    rewards = _rewards(run)
                    if rewards.size:
                        curves.append(moving_average(rewards, default_window(rewards.size)))
            if not curves:
                continue
            length = min(c.size for c in curves)
            stack = np.stack([c[:length] for c in curves])
            episodes = np.arange(1, length + 1)
            colour = algo_colour(algo)
            ax.plot(episodes, stack.mean(0), color=colour, label=f"{algo} ({_seeds(len(curves))})")
            ax.fill_between(episodes, stack.min(0), stack.max(0), color=colour, alpha=0.2)
        ax.set_title(f"{world} world")
        ax.set_xlabel("training episode")
        ax.set_ylabel("episode reward (moving average)")
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out_path)
    return out_path


def plot_success_along_training(runs: list[Run], out_path: Path) -> Path | None:
    """Test-protocol SR at the periodic evaluations (``train.eval_every_episodes``): one thin line
    per seed, a thick one for the mean over seeds; None when no run has periodic evaluations."""
    if not any(r.results.get("periodic_eval") for r in runs):
        return None
    fig, panels = _panels_per_world(runs)
    for ax, world in panels:
        for algo in sorted({r.results["algo"] for r in runs if r.results["world"] == world}):
            colour = algo_colour(algo)
            by_episode: dict[int, list[float]] = defaultdict(list)
            for run in sorted((r for r in runs if r.key == (world, algo)), key=lambda r: r.results["seed"]):
                points = [(e["episode"], 100 * e["success_rate"]) for e in run.results.get("periodic_eval", [])]
                if points:
                    ax.plot(*zip(*points, strict=True), color=colour, linewidth=0.7, alpha=0.4)
                for episode, sr in points:
                    by_episode[episode].append(sr)
            if by_episode:
                episodes = sorted(by_episode)
                seeds = max(len(v) for v in by_episode.values())
                mean = [float(np.mean(by_episode[e])) for e in episodes]
                label = f"{algo} (mean of {_seeds(seeds)})"
                ax.plot(episodes, mean, color=colour, linewidth=2, marker="o", label=label)
        _style_panel(ax, world, "training episode", "test-protocol success rate (%)", (-2, 102))
        ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out_path)
    return out_path


def plot_trajectories_grid(runs: list[Run], out_path: Path) -> Path:
    """Figure 5: each algorithm's test trajectories in each world (the lowest seed's run)."""
    worlds = sorted({r.results["world"] for r in runs}, key=world_rank)
    algos = sorted({r.results["algo"] for r in runs})
    fig, axes = world_grid(len(algos), len(worlds))
    colours = {"success": "tab:green", "collision": "tab:red", "timeout": "tab:orange"}
    for i, algo in enumerate(algos):
        for j, world in enumerate(worlds):
            ax = axes[i][j]
            candidates = sorted((r for r in runs if r.key == (world, algo)), key=lambda r: r.results["seed"])
            if not candidates:
                ax.axis("off")
                continue
            run = candidates[0]
            draw_world(ax, run.world(), goal_radius=run.goal_radius())
            trajectories_path = run.path / "trajectories.json"
            trials = run.results["eval"]["trial_outcomes"]
            if trajectories_path.exists():
                for path, trial in zip(json.loads(trajectories_path.read_text()), trials, strict=True):
                    xy = np.asarray(path)
                    ax.plot(xy[:, 0], xy[:, 1], color=colours[trial["outcome"]], linewidth=0.6, alpha=0.5)
            sr = 100 * run.results["eval"]["success_rate"]
            ax.set_title(f"{algo}, {world} (seed {run.results['seed']}): SR {sr:.0f} %", fontsize=9)
    return save_with_outcome_legend(fig, axes, colours, out_path)


def baseline_section(
    rows: list[dict[str, Any]], aggregate_rows: list[dict[str, Any]], baseline: list[Path], out_dir: Path
) -> str:
    """The report's comparison with another run set: each cell's SR (comparison.md) and whether
    DDQN beats DQN in each set (improvement.md)."""
    baseline_cells, scores = load_baseline(baseline)
    comparison = write_comparison(compare_run_sets(cell_values(rows), baseline_cells), out_dir)
    improvement = write_improvement_comparison(aggregate_rows, aggregate_statistics(scores), out_dir)
    return (
        f"\n## Against the baseline ({', '.join(str(p) for p in baseline)})\n\n"
        + comparison.read_text()
        + "\nDoes DDQN beat DQN, here and in the baseline (95 % stratified bootstrap intervals):\n\n"
        + improvement.read_text()
    )


def write_report(paths: list[Path], out_dir: Path, baseline: list[Path] | None = None) -> dict[str, Any]:
    """Table 1, runs.csv, the DDQN-DQN statements and the figures; with ``baseline`` (other run folders
    or a published runs.csv) also each cell against the baseline's (``comparison.md``)."""
    runs = find_runs(paths)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = summarise(runs)
    markdown, table_csv = write_tables(rows, out_dir)
    statements = compare_algorithms(rows, runs)
    runs_csv = write_runs_csv(runs, out_dir)
    scores = run_scores(runs)
    aggregate_rows = aggregate_statistics(scores)
    aggregate = write_aggregate(aggregate_rows, out_dir)
    variants = write_variants(variant_rows(runs, scores), out_dir) if has_variants(runs) else None
    profiles = plot_performance_profiles(runs, out_dir / "performance_profiles.png")
    comparison = baseline_section(rows, aggregate_rows, baseline, out_dir) if baseline else ""
    evaluations = write_evaluations(runs, out_dir)
    failures = write_failures(runs, out_dir)  # (failures.md, failed_trials.csv, FAILURES_FIGURE)
    figure4 = plot_learning_curves(runs, out_dir / "figure4_learning_curves.png")
    figure5 = plot_trajectories_grid(runs, out_dir / "figure5_trajectories.png")
    along = plot_success_along_training(runs, out_dir / "success_along_training.png")
    report = out_dir / "report.md"
    report.write_text(
        "# tb3rl reproduction of Table 1 and Figures 4-5\n\n"
        f"{len(runs)} runs from: {', '.join(str(p) for p in paths)}\n\n## Table 1\n\n"
        + markdown.read_text()
        + "\n## DDQN versus DQN\n\n"
        + ("\n".join(statements) if statements else "No world has both algorithms with matching seeds.")
        + (f"\n\n## Other evaluations of the final networks\n\n{evaluations.read_text()}" if evaluations else "")
        + (
            f"\n\n## Where the failing trials end\n\n{failures[0].read_text()}\n![Failures]({FAILURES_FIGURE})"
            if failures
            else ""
        )
        + "\n\n## Aggregate statistics\n\n"
        + aggregate.read_text()
        + "\n![Performance profiles](performance_profiles.png)\n"
        + (f"\n## Variants against DQN and DDQN\n\n{variants.read_text()}" if variants else "")
        + comparison
        + "\n## Figures\n\n![Figure 4](figure4_learning_curves.png)\n\n![Figure 5](figure5_trajectories.png)\n"
        + ("\n![Test-protocol success rate along training](success_along_training.png)\n" if along is not None else "")
    )
    return {
        "runs": len(runs),
        "rows": rows,
        "statements": statements,
        "files": [report, markdown, table_csv, runs_csv, aggregate, profiles, figure4, figure5]
        + ([along] if along is not None else [])
        + ([evaluations] if evaluations is not None else [])
        + (list(failures) if failures is not None else [])
        + ([variants] if variants is not None else []),
        "comparison": comparison,
    }
