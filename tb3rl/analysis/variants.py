"""The variant study's table: every algorithm of a run set against DQN and DDQN.

Per world and over the worlds: the interquartile mean of the final and along-training success rates,
the probability that a run of the variant beats a DQN run and a DDQN run (final networks, with
stratified bootstrap intervals: ``tb3rl.analysis.statistics``), and sample efficiency - the episodes until
the test protocol (every ``train.eval_every_episodes``) first reaches 95 %, the median over the runs
that reach it, and how many do.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from tb3rl.analysis import statistics
from tb3rl.analysis.runs import Run, Scores, Section, world_groups, write_section
from tb3rl.analysis.statistics import interval_text

SOLVED = 0.95  # the success rate that counts as solved (the population issue's time-to-solve target)
BASELINES = ("dqn", "ddqn")  # the paper's two algorithms, which every variant is compared with


def episodes_to_solve(results: dict[str, Any]) -> int | None:
    """The first periodic evaluation's episode at which the test protocol reached ``SOLVED``, or None."""
    for entry in results.get("periodic_eval") or []:
        if entry["success_rate"] >= SOLVED:
            return int(entry["episode"])
    return None


def has_variants(runs: list[Run]) -> bool:
    return any(run.results["algo"] not in BASELINES for run in runs)


def ordered_algorithms(names: set[str]) -> list[str]:
    """DQN and DDQN first, then the variants by name."""
    return sorted(
        names, key=lambda name: (name not in BASELINES, BASELINES.index(name) if name in BASELINES else 0, name)
    )


def against_baselines(scores: Scores, group: list[str], algo: str) -> dict[str, Any]:
    """Over a group of worlds where ``algo`` has runs in each: the IQM of its final and along-training
    SR, and P(a run of it beats a DQN / DDQN run) of the final networks, where the baseline has runs too."""
    final, along = scores["final"], scores["along"]
    row: dict[str, Any] = {
        "iqm_final": statistics.iqm_interval([final[(w, algo)] for w in group]),
        "iqm_along": statistics.iqm_interval([along[(w, algo)] for w in group])
        if all(along.get((w, algo)) for w in group)
        else None,
    }
    for base in BASELINES:
        comparable = algo != base and all(final.get((w, base)) for w in group)
        row[f"p_over_{base}"] = (
            statistics.improvement_interval([final[(w, algo)] for w in group], [final[(w, base)] for w in group])
            if comparable
            else None
        )
    return row


def variant_rows(runs: list[Run], scores: Scores) -> list[dict[str, Any]]:
    """One row per (worlds, algorithm) where the algorithm has runs in every world of the group."""
    rows = []
    for label, group in world_groups({run.results["world"] for run in runs}):
        for algo in ordered_algorithms({run.results["algo"] for run in runs}):
            if not all(scores["final"].get((w, algo)) for w in group):
                continue
            solved = [episodes_to_solve(r.results) for r in runs if r.key[1] == algo and r.key[0] in group]
            reached = [e for e in solved if e is not None]
            rows.append(
                {
                    "worlds": label,
                    "algo": algo,
                    "runs": len(solved),
                    **against_baselines(scores, group, algo),
                    "episodes_to_solve": float(np.median(reached)) if reached else None,
                    "solved": len(reached),
                }
            )
    return rows


def write_variants(rows: list[dict[str, Any]], out_dir: Path) -> Section:
    """variants.md and variants.csv."""
    lines = [
        "| worlds | algo | runs | IQM SR final (%) | IQM SR along (%) | P(> DQN) | P(> DDQN) "
        f"| episodes to {SOLVED:.0%} (median) | runs reaching it |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    with open(out_dir / "variants.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["worlds", "algo", "runs", "statistic", "point", "ci95_low", "ci95_high"])
        for row in rows:
            episodes = "-" if row["episodes_to_solve"] is None else f"{row['episodes_to_solve']:.0f}"
            cells = [interval_text(row["iqm_final"]), interval_text(row["iqm_along"])]
            cells += [interval_text(row["p_over_dqn"], 2), interval_text(row["p_over_ddqn"], 2)]
            lines.append(
                f"| {row['worlds']} | {row['algo']} | {row['runs']} | {' | '.join(cells)} "
                f"| {episodes} | {row['solved']} of {row['runs']} |"
            )
            for statistic in ("iqm_final", "iqm_along", "p_over_dqn", "p_over_ddqn"):
                if row[statistic] is not None:
                    writer.writerow([row["worlds"], row["algo"], row["runs"], statistic, *row[statistic]])
            if row["episodes_to_solve"] is not None:
                writer.writerow(
                    [row["worlds"], row["algo"], row["runs"], "episodes_to_solve", row["episodes_to_solve"]]
                )
    return write_section(
        out_dir / "variants.md",
        "Every algorithm of the run set: interquartile mean of the success rates (final networks, and the "
        "mean of the periodic test-protocol evaluations along training), the probability that one of its "
        "runs beats a DQN or DDQN run (final networks; ties count half), each with a 95 % stratified "
        f"bootstrap interval, and the episodes until the test protocol first reached {SOLVED:.0%} (the "
        "median over the runs that reached it).\n\n" + "\n".join(lines) + "\n",
        out_dir / "variants.csv",
    )
