"""All published run sets on one page: each set's Table 1 success rates next to the paper's,
whether DDQN beats DQN per world and over worlds in each set, and whether any other algorithm of a
set (a variant, an actor-critic) beats either of them.

A set is named on the command line (a threshold set, a trainer) and may span several reports, as a
protocol run one world at a time does; the summary reads only their ``runs.csv`` (see
``tb3rl.analysis.tables.write_runs_csv``), so it needs no run folders and scores the final networks only.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from tb3rl.analysis.runs import world_groups
from tb3rl.analysis.statistics import interval_text, mean_ci
from tb3rl.analysis.tables import (
    PAPER_TABLE,
    aggregate_statistics,
    csv_scores,
    improvement_verdict,
    mean_text,
    read_runs_csv,
)
from tb3rl.analysis.variants import BASELINES, against_baselines, ordered_algorithms
from tb3rl.errors import UserInputError
from tb3rl.worlds import world_rank

Cells = dict[tuple[str, str], dict[str, list[float]]]  # (world, algo) -> {"sr": [...], "et": [...]}


def load_run_set(name: str, paths: list[Path]) -> Cells:
    """One set's cells from its reports (folders holding runs.csv, or runs.csv files). Reports may
    share a cell when they hold other seeds of it at the same budget (a set extended by more seeds);
    a seed in two reports, or one cell trained for different budgets, is refused."""
    cells: Cells = {}
    origin: dict[tuple[str, str], Path] = {}
    for path in paths:
        csv_path = path / "runs.csv" if path.is_dir() else path
        if not csv_path.is_file():
            raise UserInputError(f"set '{name}': {csv_path} not found (expected a report folder or its runs.csv)")
        for key, cell in read_runs_csv(csv_path, f"set '{name}'").items():
            if key in cells:
                _check_extension(f"set '{name}': cell {key[0]}/{key[1]}", cells[key], origin[key], cell, csv_path)
                cells[key] = {column: cells[key][column] + cell[column] for column in cell}
            else:
                cells[key], origin[key] = cell, csv_path
    return cells


def _check_extension(
    where: str, have: dict[str, list[float]], first: Path, more: dict[str, list[float]], path: Path
) -> None:
    """More seeds of a cell: none of them already in it, trained for the same episodes."""
    repeated = sorted(set(have["seed"]) & set(more["seed"]))
    if repeated:
        raise UserInputError(f"{where}: seed {repeated[0]} is in both {first} and {path}")
    if set(have["episodes"]) != set(more["episodes"]):
        raise UserInputError(
            f"{where}: trained for {sorted(set(have['episodes']))} episodes in {first}, "
            f"{sorted(set(more['episodes']))} in {path} (expected the same budget)"
        )


def _cell_order(sets: dict[str, Cells]) -> list[tuple[str, str]]:
    keys = {key for cells in sets.values() for key in cells}
    return sorted(keys, key=lambda k: (world_rank(k[0]), k[1] != "dqn", k[1]))


def _sr_text(cell: dict[str, list[float]] | None) -> str:
    if not cell:
        return "not run"
    return f"{mean_text(*mean_ci(cell['sr']), 1)} ({len(cell['sr'])})"


def success_table(sets: dict[str, Cells]) -> list[str]:
    """Markdown rows: per (world, algo), each set's mean SR +- 95 % t-interval (seeds), the paper's SR."""
    lines = [
        "| world | algo | " + " | ".join(sets) + " | paper |",
        "|---|---|" + "---|" * (len(sets) + 1),
    ]
    for world, algo in _cell_order(sets):
        paper = PAPER_TABLE.get((world, algo))
        row = [_sr_text(cells.get((world, algo))) for cells in sets.values()]
        paper_sr = f"{paper[2]:.0f}" if paper else "-"
        lines.append(f"| {world} | {algo.upper()} | " + " | ".join(row) + f" | {paper_sr} |")
    return lines


def improvement_rows(sets: dict[str, Cells]) -> list[dict[str, Any]]:
    """Per set, per world and over all its worlds: P(DDQN > DQN) of the final networks, with its
    95 % stratified bootstrap interval (tb3rl.analysis.tables.aggregate_statistics)."""
    rows = []
    for name, cells in sets.items():
        for row in aggregate_statistics(csv_scores(cells)):
            rows.append({"set": name, **row})
    return rows


def improvement_table(rows: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| set | worlds | score | IQM SR DQN (%) | IQM SR DDQN (%) | P(DDQN > DQN) | what it says |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        score = "final network" if row["score"] == "final" else "mean along training"
        lines.append(
            f"| {row['set']} | {row['worlds']} | {score} | {interval_text(row['iqm_dqn'])} "
            f"| {interval_text(row['iqm_ddqn'])} "
            f"| {interval_text(row['p_ddqn_better'], 2)} | {improvement_verdict(row['p_ddqn_better'])} |"
        )
    return lines


def challenger_rows(sets: dict[str, Cells]) -> list[dict[str, Any]]:
    """Per set, per world and over all its worlds (where it ran in each): every algorithm other than
    DQN and DDQN, its IQM of SR and P(> DQN), P(> DDQN) of the final networks (tb3rl.analysis.variants)."""
    rows = []
    for name, cells in sets.items():
        scores = csv_scores(cells)
        challengers = [a for a in ordered_algorithms({algo for _, algo in cells}) if a not in BASELINES]
        for label, group in world_groups({world for world, _ in cells}):
            for algo in challengers:
                if all(cells.get((w, algo)) for w in group):
                    runs = sum(len(cells[(w, algo)]["sr"]) for w in group)
                    rows.append(
                        {
                            "set": name,
                            "worlds": label,
                            "algo": algo,
                            "runs": runs,
                            **against_baselines(scores, group, algo),
                        }
                    )
    return rows


def challenger_table(rows: list[dict[str, Any]]) -> list[str]:
    lines = [
        "| set | worlds | algo | runs | IQM SR final (%) | IQM SR along (%) | P(> DQN) | P(> DDQN) "
        "| against DDQN, what it says |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['set']} | {row['worlds']} | {row['algo']} | {row['runs']} | {interval_text(row['iqm_final'])} "
            f"| {interval_text(row['iqm_along'])} "
            f"| {interval_text(row['p_over_dqn'], 2)} | {interval_text(row['p_over_ddqn'], 2)} "
            f"| {improvement_verdict(row['p_over_ddqn'], row['algo'], 'DDQN')} |"
        )
    return lines


def write_summary_csv(
    sets: dict[str, Cells], rows: list[dict[str, Any]], challengers: list[dict[str, Any]], out_dir: Path
) -> Path:
    """summary.csv: one row per (set, world, algo) cell and per (set, worlds) improvement."""
    path = out_dir / "summary.csv"
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["set", "worlds", "algo_or_pair", "statistic", "point", "ci95_low", "ci95_high", "runs"])
        for name, cells in sets.items():
            for world, algo in _cell_order({name: cells}):
                values = cells[(world, algo)]["sr"]
                mean, half = mean_ci(values)
                low, high = (mean - half, mean + half) if half is not None else (mean, mean)
                writer.writerow([name, world, algo, "mean_sr_t95", mean, low, high, len(values)])
        for row in rows:
            if row["p_ddqn_better"] is not None:
                statistic = "p_improvement" if row["score"] == "final" else "p_improvement_along"
                writer.writerow([row["set"], row["worlds"], "ddqn>dqn", statistic, *row["p_ddqn_better"], ""])
        for row in challengers:
            writer.writerow([row["set"], row["worlds"], row["algo"], "iqm_sr", *row["iqm_final"], row["runs"]])
            if row["iqm_along"] is not None:
                writer.writerow(
                    [row["set"], row["worlds"], row["algo"], "iqm_sr_along", *row["iqm_along"], row["runs"]]
                )
            for base in BASELINES:
                if row[f"p_over_{base}"] is not None:
                    pair = f"{row['algo']}>{base}"
                    writer.writerow([row["set"], row["worlds"], pair, "p_improvement", *row[f"p_over_{base}"], ""])
    return path


def write_summary(named_paths: dict[str, list[Path]], out_dir: Path) -> dict[str, Any]:
    """summary.md and summary.csv for the named run sets, in the order given."""
    if not named_paths:
        raise UserInputError("no run sets given (expected --set NAME REPORT [REPORT ...])")
    if out_dir.exists() and not out_dir.is_dir():
        raise UserInputError(f"--out {out_dir}: is a file (expected a folder for summary.md and summary.csv)")
    sets = {name: load_run_set(name, paths) for name, paths in named_paths.items()}
    rows, challengers = improvement_rows(sets), challenger_rows(sets)
    out_dir.mkdir(parents=True, exist_ok=True)
    sources = "\n".join(f"- {name}: " + ", ".join(f"`{p}`" for p in paths) for name, paths in named_paths.items())
    text = (
        "# Results across run sets\n\n"
        f"Sets (each read from its reports' runs.csv):\n\n{sources}\n\n"
        "Success rate (%) of the final networks by the paper's test protocol (100 trials, epsilon 0.1), "
        "mean +- 95 % t-interval over seeds (number of seeds), against the paper's Table 1:\n\n"
        + "\n".join(success_table(sets))
        + "\n\nInterquartile mean of the runs' success rates and the probability that a DDQN run beats a DQN "
        "run (ties count half; 'all worlds' averages the worlds), with 95 % stratified bootstrap intervals "
        "(Agarwal et al., NeurIPS 2021; resampled in seed order, as a report does); the final networks, and the "
        "mean of the test protocol along training where every run of the cells has it in its runs.csv:\n\n"
        + "\n".join(improvement_table(rows))
        + "\n"
        + _challenger_text(challengers)
    )
    markdown = out_dir / "summary.md"
    markdown.write_text(text)
    csv_path = write_summary_csv(sets, rows, challengers, out_dir)
    return {"markdown": markdown, "csv": csv_path, "rows": rows, "challengers": challengers, "text": text}


def _challenger_text(rows: list[dict[str, Any]]) -> str:
    if not rows:
        return ""
    return (
        "\nEvery other algorithm of a set against DQN and DDQN (the same statistics; a world where a baseline "
        "has no runs gives no probability over it):\n\n" + "\n".join(challenger_table(rows)) + "\n"
    )
