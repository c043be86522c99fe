"""The report's figures: Figures 4-5 of the paper, success along training, performance profiles."""

from __future__ import annotations

import warnings
import zlib
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from tb3rl.analysis import statistics
from tb3rl.analysis.runs import Run
from tb3rl.analysis.tables import seeds_text
from tb3rl.envs.render import draw_world, save_with_outcome_legend, world_grid
from tb3rl.training.plots import default_window, moving_average, read_scalar_csv
from tb3rl.worlds import world_rank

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
    "sac": "tab:pink",
    "td3": "tab:olive",
    "ddpg": "tab:gray",
    "sac_discrete": "gold",
    "ppo": "crimson",
}


SPARE_COLOURS = ("teal", "black", "navy")


def algo_colour(algo: str) -> str:
    """A named algorithm's own colour; a user's own one a spare colour picked by its name (stable
    across reports; two such names may share one)."""
    return ALGO_COLOURS.get(algo) or SPARE_COLOURS[zlib.crc32(algo.encode()) % len(SPARE_COLOURS)]


def plot_performance_profiles(runs: list[Run], out_path: Path) -> Path:
    """Per world: the fraction of runs (final networks) whose SR is at least each threshold."""
    thresholds = np.linspace(0, 100, 201)
    fig, panels = _panels_per_world(runs)
    for ax, world in panels:
        for algo in sorted({r.results["algo"] for r in runs if r.results["world"] == world}):
            scores = [100 * r.results["eval"]["success_rate"] for r in runs if r.key == (world, algo)]
            profile = statistics.performance_profile(scores, thresholds)
            ax.step(
                thresholds, profile, where="post", color=algo_colour(algo), label=f"{algo} ({seeds_text(len(scores))})"
            )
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
            ax.plot(episodes, stack.mean(0), color=colour, label=f"{algo} ({seeds_text(len(curves))})")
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
                label = f"{algo} (mean of {seeds_text(seeds)})"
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
            trials = run.results["eval"]["trial_outcomes"]
            if (trajectories := run.trajectories()) is not None:
                for path, trial in zip(trajectories, trials, strict=True):
                    xy = np.asarray(path)
                    ax.plot(xy[:, 0], xy[:, 1], color=colours[trial["outcome"]], linewidth=0.6, alpha=0.5)
            sr = 100 * run.results["eval"]["success_rate"]
            ax.set_title(f"{algo}, {world} (seed {run.results['seed']}): SR {sr:.0f} %", fontsize=9)
    return save_with_outcome_legend(fig, axes, colours, out_path)
