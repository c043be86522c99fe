"""Table 1, runs.csv, the other tables and the comparisons with another run set, as Markdown and CSV."""

from __future__ import annotations

import csv
import io
import math
import re
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from tb3rl.analysis import statistics
from tb3rl.analysis.runs import (
    Run,
    Scores,
    Section,
    along_training_sr,
    find_runs,
    run_order,
    run_scores,
    world_groups,
    write_section,
)
from tb3rl.analysis.statistics import EXACT_PERMUTATIONS, interval_text, mean_ci, sign_test_p
from tb3rl.errors import UserInputError
from tb3rl.files import read_regular_text
from tb3rl.worlds import world_rank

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


def write_tables(rows: list[dict[str, Any]], out_dir: Path) -> Section:
    """table1.md (with how to read it) and table1.csv from the per-cell rows."""
    lines = ["| " + " | ".join(TABLE1_HEADER) + " |", "|" + "---|" * len(TABLE1_HEADER)]
    lines += ["| " + " | ".join(table1_cells(row)) + " |" for row in rows]
    markdown = (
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
    return write_section(out_dir / "table1.md", markdown, table_csv)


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
# optional: the mean test-protocol SR along training, empty for a run without periodic evaluations
# (older reports have no such column)
RUNS_CSV_ALONG = "sr_along"


def write_runs_csv(runs: list[Run], out_dir: Path) -> Path:
    """runs.csv: one row per run (SR in %, ET over all trials), what a later report compares with."""
    path = out_dir / "runs.csv"
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow([*RUNS_CSV_FIELDS, RUNS_CSV_ALONG])
        for run in sorted(runs, key=run_order):
            ev = run.results["eval"]
            world, algo = run.key
            row = (world, algo, run.results["seed"], run.results["counters"]["episodes"])
            along = along_training_sr(run)
            writer.writerow([*row, 100 * ev["success_rate"], ev["time_mean_all"], "" if along is None else along])
    return path


def write_evaluations(runs: list[Run], out_dir: Path) -> Section | None:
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
    return write_section(out_dir / "evaluations.md", "\n".join(lines) + "\n", out_dir / "evaluations.csv")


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


RUNS_CSV_LIMIT = 16 * 2**20  # bytes: far above any run set's table, so a huge file is refused, not parsed
_NAME = re.compile(r"[a-z0-9_]{1,64}")  # a world or algorithm name as our configs spell it


def read_runs_csv(path: Path, role: str = "baseline") -> dict[tuple[str, str], dict[str, list[Any]]]:
    """A published run set's runs.csv (see write_runs_csv) as cell_values gives it, with each run's
    along-training SR (None where the file has none); ``role`` names it in the error (the report's
    baseline, a summary's set). Errors name the line and column, never echo the file's text."""
    cells: dict[tuple[str, str], dict[str, list[Any]]] = defaultdict(
        lambda: {"seed": [], "sr": [], "et": [], "episodes": [], "along": []}
    )
    expected = f"expected a runs.csv with columns {list(RUNS_CSV_FIELDS)} and optionally {RUNS_CSV_ALONG}"
    try:
        rows = csv.DictReader(io.StringIO(read_regular_text(path, RUNS_CSV_LIMIT), newline=""))
        if not set(RUNS_CSV_FIELDS) <= set(rows.fieldnames or []):
            raise _RunsCsvError("a column is missing")
        for line, row in enumerate(rows, start=2):
            world, algo = (_runs_csv_name(row, column, line) for column in ("world", "algo"))
            cell = cells[(world, algo)]
            cell["sr"].append(_runs_csv_number(row, "sr", line, 100))
            cell["et"].append(_runs_csv_number(row, "et_all", line, math.inf))
            cell["along"].append(_runs_csv_number(row, RUNS_CSV_ALONG, line, 100) if row.get(RUNS_CSV_ALONG) else None)
            cell["seed"].append(int(_runs_csv_number(row, "seed", line, 2**31, whole=True)))
            cell["episodes"].append(int(_runs_csv_number(row, "episodes", line, 2**31, whole=True)))
    except UserInputError as error:  # a link, a fifo, too large, not UTF-8: the message names only the path
        raise UserInputError(f"{role}: {error}") from None
    except _RunsCsvError as error:
        raise UserInputError(f"{role} '{path}': {expected} ({error})") from None
    except OSError as error:
        raise UserInputError(f"{role} '{path}': cannot be read ({error.strerror})") from None
    except csv.Error:
        raise UserInputError(f"{role} '{path}': {expected} (not in CSV form)") from None
    return dict(cells)


class _RunsCsvError(ValueError):
    """A runs.csv line that does not hold what write_runs_csv writes; the message quotes none of it."""


def _runs_csv_name(row: dict[str, Any], column: str, line: int) -> str:
    value = row.get(column)
    if not isinstance(value, str) or not _NAME.fullmatch(value):
        raise _RunsCsvError(f"line {line}: {column} is not a name of lower-case letters, digits and _")
    return value


def _runs_csv_number(row: dict[str, Any], column: str, line: int, high: float, whole: bool = False) -> float:
    """A finite number in [0, high] (a whole one where ``whole``), or an error naming line and column."""
    try:
        value = float(row.get(column) or "")
    except ValueError:
        value = math.nan
    if not (0 <= value <= high and value < math.inf) or (whole and not value.is_integer()):
        kind = "a whole number" if whole else "a number"
        bound = f"in 0-{high:.0f}" if high < math.inf else ">= 0 and finite"
        raise _RunsCsvError(f"line {line}: {column} is not {kind} {bound}")
    return value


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


def csv_scores(cells: dict[tuple[str, str], dict[str, list[Any]]]) -> Scores:
    """The scores of a run set read from runs.csv: the final SR, and the along-training SR of the
    cells where every run has one."""
    along = {key: cell["along"] for key, cell in cells.items() if all(v is not None for v in cell["along"])}
    return {"final": {key: cell["sr"] for key, cell in cells.items()}, "along": along}


def load_baseline(paths: list[Path]) -> tuple[dict[tuple[str, str], dict[str, list[float]]], Scores]:
    """A baseline's cells and scores: from its run folders, or from a published runs.csv (a run set
    whose folders are not kept; along-training scores only where its runs.csv has them)."""
    if len(paths) == 1 and paths[0].suffix == ".csv":
        cells = read_runs_csv(paths[0])
        return cells, csv_scores(cells)
    runs = find_runs(paths)
    return cell_values(summarise(runs)), run_scores(runs)


def write_comparison(cells: list[dict[str, Any]], out_dir: Path, baseline_name: str = "baseline") -> Section:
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
                f"| {c['world']} | {c['algo']} | {mean_text(*c['sr'], 1)} ({seeds_text(c['seeds'])}) "
                f"| {mean_text(*c['baseline_sr'], 1)} ({seeds_text(c['baseline_seeds'])}) | {mean_text(*c['et_all'])} "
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
    return write_section(out_dir / "comparison.md", "\n".join(lines) + "\n", out_dir / "comparison.csv")


def aggregate_statistics(scores: Scores) -> list[dict[str, Any]]:
    """Per world and over all worlds: each algorithm's IQM of SR, and the probability that DDQN
    improves on DQN, for final and along-training scores, with stratified bootstrap intervals."""
    rows = []
    for label, group in world_groups({key[0] for key in scores["final"]}):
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


def write_improvement_comparison(mine: list[dict[str, Any]], theirs: list[dict[str, Any]], out_dir: Path) -> Section:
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
    return write_section(out_dir / "improvement.md", "\n".join(lines) + "\n")


def improvement_verdict(interval: statistics.Interval | None, first: str = "DDQN", second: str = "DQN") -> str:
    """What P(first > second) with its interval says."""
    if interval is None:
        return "-"
    _, low, high = interval
    if low > 0.5:
        return f"{first} better"
    if high < 0.5:
        return f"{second} better"
    return "cannot tell (the interval holds 0.5)"


def write_aggregate(rows: list[dict[str, Any]], out_dir: Path) -> Section:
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
    return write_section(
        out_dir / "aggregate.md",
        "Interquartile mean (IQM) of the runs' success rates and the probability that a DDQN run beats a "
        "DQN run (ties count half; averaged over worlds for 'all worlds'), each with a 95 % stratified "
        f"bootstrap interval ({statistics.BOOTSTRAP_RESAMPLES} resamples of each world's runs; Agarwal et "
        "al., NeurIPS 2021). 'Mean along training' scores a run by its mean over the periodic test-protocol "
        "evaluations instead of its final network.\n\n" + "\n".join(lines) + "\n",
        out_dir / "aggregate.csv",
    )


def seeds_text(count: int) -> str:
    return f"{count} seed{'s' if count != 1 else ''}"
