"""Where the failing test trials end: per cell and goal, collision or timeout, and the nearest obstacle.

The science issue asks, for every cell that misses the paper, whether the world, the thresholds or
the learning is to blame; a trial's last position (``trajectories.json``) and its outcome
(``results.json``) answer most of it: the obstacle a collision hit, the goal a timeout never reached.
"""

from __future__ import annotations

import csv
import math
from collections import Counter, defaultdict
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tb3rl.analysis.runs import TRAJECTORIES, Run, Section, write_section
from tb3rl.envs.render import draw_world, save_with_outcome_legend, world_grid
from tb3rl.sim.geometry import WorldGeometry
from tb3rl.sim.motion import ObstacleMotion
from tb3rl.worlds import World, describe_obstacle, world_rank

FAILURES_FIGURE = "failures.png"
OUTCOME_COLOURS = {"collision": "tab:red", "timeout": "tab:orange"}


@dataclass(frozen=True)
class FailedTrial:
    """One test-protocol trial that did not reach its goal, and where it ended (a row of failed_trials.csv)."""

    world: str
    algo: str
    seed: int
    trial: int
    goal: int  # 1-based, as the report's goal columns (G1-G4)
    outcome: str  # collision | timeout
    end_x: float
    end_y: float
    nearest_obstacle: str  # "#k <shape at (x, y)>", k counting the world file's obstacles from 1
    clearance: float  # metres from the robot's centre to that obstacle's surface
    distance_to_goal: float
    path: list[list[float]] = field(repr=False)  # its x/y path, for the figure (not a CSV column)


class ObstacleLocator:
    """The nearest obstacle to a point, one ``WorldGeometry`` per obstacle (a world has a handful).

    A moving cylinder counts where it was at the trial's end (its obstacle clock, in ``results.json``'s
    trials), or by its whole path where the results hold no clock (written before they did): then a trial
    that ends nearer a cylinder's path than any static obstacle is named after that cylinder. Either way
    the name says "moving"."""

    PATH_SAMPLES = 4000

    def __init__(self, world: World) -> None:
        moving = set(world.moving)
        self.names = [
            f"#{k + 1} {describe_obstacle(o)}{', moving' if o in moving else ''}" for k, o in enumerate(world.obstacles)
        ]
        self.geometries = [WorldGeometry.from_world(replace(world, obstacles=(o,))) for o in world.obstacles]
        self.moving = [(world.obstacles.index(circle), circle.radius) for circle in world.moving]
        self.motion = ObstacleMotion.from_world(world) if moving else None
        self.tracks = self.motion.tracks(self.PATH_SAMPLES) if self.motion is not None else None  # [T, M, 2]

    def nearest(self, x: float, y: float, clock: float | None = None) -> tuple[str, float]:
        """(name, clearance) of the obstacle nearest (x, y); ``clock``: the obstacle clock then (s)."""
        point = torch.tensor([[x, y]], dtype=torch.float64)
        gaps = [float(g.clearance(point)[0]) for g in self.geometries]
        if self.motion is not None:
            if clock is None:
                distances = torch.linalg.vector_norm(self.tracks - point, dim=-1).amin(0)  # [M], by path
            else:
                centres = self.motion.centers(torch.tensor(clock, dtype=torch.float64))  # [M, 2]
                distances = torch.linalg.vector_norm(centres - point, dim=-1)
            for (k, radius), distance in zip(self.moving, distances.tolist(), strict=True):
                gaps[k] = distance - radius
        k = int(np.argmin(gaps))
        return self.names[k], gaps[k]


def failed_trials(runs: list[Run]) -> list[FailedTrial]:
    """Every trial of the runs' test protocol that did not reach its goal (runs without
    ``trajectories.json`` are left out: ``eval.save_trajectories=false``)."""
    locators: dict[World, ObstacleLocator] = {}
    failures = []
    for run in sorted(runs, key=lambda r: (r.key, r.results["seed"])):
        trajectories = run.trajectories()
        if trajectories is None:
            continue
        world = run.world()
        if world not in locators:
            locators[world] = ObstacleLocator(world)
        locator = locators[world]
        goals = world.test_goals
        for index, (trajectory, trial) in enumerate(
            zip(trajectories, run.results["eval"]["trial_outcomes"], strict=True)
        ):
            if trial["outcome"] == "success":
                continue
            x, y = trajectory[-1]
            start = trial.get("obstacle_clock")
            name, gap = locator.nearest(x, y, None if start is None else start + trial["time"])
            gx, gy = goals[trial["goal_index"]]
            world_name, algo = run.key
            failures.append(
                FailedTrial(
                    world=world_name,
                    algo=algo,
                    seed=run.results["seed"],
                    trial=index,
                    goal=trial["goal_index"] + 1,
                    outcome=trial["outcome"],
                    end_x=x,
                    end_y=y,
                    nearest_obstacle=name,
                    clearance=gap,
                    distance_to_goal=math.hypot(gx - x, gy - y),
                    path=trajectory,
                )
            )
    return failures


def failure_rows(runs: list[Run], failures: list[FailedTrial]) -> list[dict[str, Any]]:
    """Per (world, algo, goal): trials, collisions, timeouts, the obstacle most collisions end at,
    and how far from the goal the failures end (a collision just outside the goal circle says more
    about the threshold than about the learning)."""
    trials: Counter[tuple[str, str, int]] = Counter()
    for run in runs:
        if (run.path / TRAJECTORIES).is_file():
            for index, goal in enumerate(run.results["eval"]["per_goal"], start=1):
                trials[(*run.key, index)] += goal["trials"]
    grouped: dict[tuple[str, str, int], list[FailedTrial]] = defaultdict(list)
    for failure in failures:
        grouped[(failure.world, failure.algo, failure.goal)].append(failure)
    rows = []
    for key in sorted(trials, key=lambda k: (world_rank(k[0]), k[1], k[2])):
        cell = grouped.get(key, [])
        collisions = [f for f in cell if f.outcome == "collision"]
        timeouts = [f for f in cell if f.outcome == "timeout"]
        hit = Counter(f.nearest_obstacle for f in collisions).most_common(1)
        rows.append(
            {
                "world": key[0],
                "algo": key[1],
                "goal": key[2],
                "trials": trials[key],
                "failures": len(cell),
                "collisions": len(collisions),
                "timeouts": len(timeouts),
                "seeds_failing": len({f.seed for f in cell}),
                "most_hit_obstacle": hit[0][0] if hit else "",
                "most_hit_count": hit[0][1] if hit else 0,
                "median_distance_to_goal": _median([f.distance_to_goal for f in cell]),
            }
        )
    return rows


def _median(values: list[float]) -> float | None:
    return float(np.median(values)) if values else None


def write_failures(runs: list[Run], out_dir: Path) -> Section | None:
    """``failures.md`` (the table per cell and goal), ``failed_trials.csv`` (one row a failing
    trial) and ``failures.png``; None when no run saved its trajectories."""
    if not any((r.path / TRAJECTORIES).is_file() for r in runs):
        return None
    failures = failed_trials(runs)
    rows = failure_rows(runs, failures)
    trials_csv = out_dir / "failed_trials.csv"
    with trials_csv.open("w", newline="") as handle:
        columns = [f.name for f in fields(FailedTrial) if f.name != "path"]
        writer = csv.DictWriter(handle, fieldnames=columns)
        writer.writeheader()
        writer.writerows({name: getattr(f, name) for name in columns} for f in failures)
    figure = plot_failures(runs, failures, out_dir / FAILURES_FIGURE)
    return write_section(out_dir / "failures.md", _failures_markdown(rows), trials_csv, figure)


def _failures_markdown(rows: list[dict[str, Any]]) -> str:
    lines = [
        "Every failing test-protocol trial of every seed, by goal: collisions, timeouts, the obstacle nearest "
        "to where most collisions ended (numbered as in the world's file) and the median distance from the "
        "goal at which the failures ended. One row a trial in `failed_trials.csv`; the trajectories in `failures.png`.",
        "",
        "| world | algo | goal | trials | failures | collisions | timeouts | seeds failing | most collisions at "
        "| failures' distance to goal (m) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        hit = f"{row['most_hit_obstacle']} ({row['most_hit_count']})" if row["most_hit_count"] else "-"
        distance = "-" if row["median_distance_to_goal"] is None else f"{row['median_distance_to_goal']:.2f}"
        lines.append(
            f"| {row['world']} | {row['algo']} | G{row['goal']} | {row['trials']} | {row['failures']} | "
            f"{row['collisions']} | {row['timeouts']} | {row['seeds_failing']} | {hit} | {distance} |"
        )
    return "\n".join(lines) + "\n"


def plot_failures(runs: list[Run], failures: list[FailedTrial], out_path: Path) -> Path:
    """Each (algorithm, world) panel: the world, and every seed's failing test trajectories (an x
    where each ended), coloured by outcome."""
    worlds = sorted({r.results["world"] for r in runs}, key=world_rank)
    algos = sorted({r.results["algo"] for r in runs})
    fig, axes = world_grid(len(algos), len(worlds))
    paths = {str(r.path): r for r in runs}
    by_run: dict[tuple[str, str, int], list[FailedTrial]] = defaultdict(list)
    for failure in failures:
        by_run[(failure.world, failure.algo, failure.seed)].append(failure)
    for i, algo in enumerate(algos):
        for j, world in enumerate(worlds):
            ax = axes[i][j]
            cell = [r for r in paths.values() if r.key == (world, algo)]
            if not cell:
                ax.axis("off")
                continue
            draw_world(ax, cell[0].world(), goal_radius=cell[0].goal_radius())
            total = failed = 0
            for run in cell:
                total += run.results["eval"]["trials"]
                mine = by_run.get((world, algo, run.results["seed"]), [])
                failed += len(mine)
                for f in mine:
                    xy = np.asarray(f.path)
                    colour = OUTCOME_COLOURS[f.outcome]
                    ax.plot(xy[:, 0], xy[:, 1], color=colour, linewidth=0.6, alpha=0.5)
                    ax.plot(f.end_x, f.end_y, marker="x", color=colour, markersize=4)
            ax.set_title(f"{algo}, {world}: {failed} of {total} trials failed ({len(cell)} seeds)", fontsize=9)
    return save_with_outcome_legend(fig, axes, OUTCOME_COLOURS, out_path)
