"""A run's lifecycle: its budget, its folder (resume, refusal, the finished folder's files), its
periodic schedule, and its episode and evaluation logging.

The trainer (tb3rl.population.trainer) and evaluation import these; nothing here imports the trainer.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase

from tb3rl.config import check_run_config
from tb3rl.training import factories
from tb3rl.training.checkpoint import IDENTITY_KEYS, CheckpointError, check_compatible, load_checkpoint
from tb3rl.training.evaluate import one_line_summary, save_evaluation
from tb3rl.training.loggers import RunLogger
from tb3rl.training.plots import plot_learning_curve
from tb3rl.training.run_folder import RESULTS_NAME, RunFolderError, note, write_json_atomic
from tb3rl.worlds import World

CHECKPOINT_NAME = "checkpoint.pt"


NO_BUFFER_NOTE = (
    "the checkpoint holds no replay buffer (train.checkpoint_buffer=false): resuming with an empty one, "
    "which is not an exact continuation"
)


def next_multiple(value: int, every: int | None) -> int | None:
    """When periodic work (log, evaluate, checkpoint) is next due: the first multiple of ``every``
    above ``value``, so a resumed run keeps its cadence; None when the work is off (every 0 or None)."""
    if not every:
        return None
    return (value // every + 1) * every


def resolve_run_dir(cfg: DictConfig) -> Path:
    if cfg.run_dir:
        return Path(cfg.run_dir)
    return Path(HydraConfig.get().runtime.output_dir)


def scaled_budget(cfg: DictConfig) -> tuple[int | None, int | None]:
    """(episodes, frames) after ``train.budget_scale``; None where that budget is not set."""
    scale = cfg.train.budget_scale
    return tuple(None if v is None else max(1, round(v * scale)) for v in (cfg.train.episodes, cfg.train.frames))


def budget_text(cfg: DictConfig) -> str:
    """The training budget in words, for the run's log."""
    episodes, frames = scaled_budget(cfg)
    return " and ".join(f"{n} {unit}" for n, unit in ((episodes, "episodes"), (frames, "frames")) if n is not None)


def check_budget(cfg: DictConfig) -> None:
    """The schema's ranges and the checks that join keys (tb3rl.config.check_run_config), in the job too:
    a config composed in code has not been through the command line's check."""
    check_run_config(cfg)


def checkpoint_to_resume(
    cfg: DictConfig,
    run_dir: Path,
    checkpoint_path: Path,
    required: tuple[str, ...],
    formats: tuple[str, ...],
) -> dict[str, Any] | None:
    """The checkpoint a run continues (holding the trainer's ``required`` keys in one of its ``formats``),
    checked against its config before anything is built (so a finished job costs nothing); None for a
    fresh start."""
    if not checkpoint_path.exists():
        if cfg.resume:
            print(f"resume=true but '{checkpoint_path}' does not exist yet: starting from scratch")
        return None
    if not cfg.resume:
        raise CheckpointError(
            f"run folder '{run_dir}' already holds a checkpoint; pass resume=true to continue it "
            "or choose another folder"
        )
    state = load_checkpoint(
        checkpoint_path, map_location=factories.resolve_device(cfg.device), required=required, formats=formats
    )
    check_compatible(state["config"], OmegaConf.to_container(cfg, resolve=True), checkpoint_path)
    return state


def start_state(cfg: DictConfig, required: tuple[str, ...], formats: tuple[str, ...]) -> dict[str, Any]:
    """``train.start_from``: the final checkpoint of the run whose agent this one continues in another
    world (weights only), checked to hold the same agent: every identity key but the world agrees."""
    path = Path(cfg.train.start_from)
    if not path.is_file():
        raise CheckpointError(f"train.start_from: '{path}' is not a checkpoint file")
    try:
        state = load_checkpoint(path, factories.resolve_device(cfg.device), required=required, formats=formats)
        keys = tuple(key for key in IDENTITY_KEYS if key != "world")
        check_compatible(state["config"], OmegaConf.to_container(cfg, resolve=True), path, keys)
    except CheckpointError as error:
        raise CheckpointError(f"train.start_from: {error}") from None
    return state


def refuse_stray_results(run_dir: Path, checkpoint_path: Path) -> None:
    """Results without the checkpoint they came from: not a run to continue, and not to overwrite."""
    if (run_dir / RESULTS_NAME).exists() and not checkpoint_path.exists():
        raise RunFolderError(
            f"run folder '{run_dir}' holds results.json but no checkpoint (an evaluation or a copied run); "
            "choose another folder"
        )


@dataclass
class FinishedRun:
    """What a trainer hands to :func:`write_run_folder` once a run's training is over."""

    cfg: DictConfig
    world: World
    counters: dict[str, int]
    recent_success: list[float]
    periodic_eval: list[dict[str, Any]]
    timing: dict[str, Any]  # wall-clock, kept out of results.json (deterministic for a config and seed)


def write_run_folder(run_dir: Path, run: FinishedRun, summary: dict[str, Any], trajectories: list) -> dict[str, Any]:
    """results.json, trajectories and pictures, timing and learning curve of a finished run."""
    cfg = run.cfg
    results = {
        "algo": cfg.algo.name,
        "world": run.world.name,
        "seed": cfg.seed,
        "counters": run.counters,
        "final_train_success_rate_100": sum(run.recent_success) / max(len(run.recent_success), 1),
        "eval": summary,
        "periodic_eval": run.periodic_eval,
    }
    label = f"{cfg.algo.name} on {run.world.name}"
    write_json_atomic(run_dir / "timing.json", run.timing)
    plot_learning_curve(
        run_dir / "csv" / "scalars" / "train" / "episode_reward.csv",
        run_dir / "learning_curve.png",
        title=f"{label}, seed {cfg.seed}",
    )
    goal_radius = cfg.env.goal_radius
    save_evaluation(run_dir, results, trajectories, run.world, label, cfg.eval.save_trajectories, goal_radius)
    note(run_dir, one_line_summary(results, run_dir))
    return {"run_dir": str(run_dir), **headline(summary)}


def log_episodes(finished: TensorDictBase, counters: dict[str, int], recent_success: deque, logger: RunLogger) -> None:
    """Count and log finished episodes (their ``next`` entries, with RewardSum and StepCounter)."""
    for reward, length, success in zip(
        finished["episode_reward"].squeeze(-1).tolist(),
        finished["step_count"].squeeze(-1).tolist(),
        finished["success"].squeeze(-1).tolist(),
        strict=True,
    ):
        counters["episodes"] += 1
        episode = counters["episodes"]
        recent_success.append(float(success))
        logger.log_scalar("train/episode_reward", reward, step=episode)
        logger.log_scalar("train/episode_length", length, step=episode)
        logger.log_scalar("train/success", float(success), step=episode)


def headline(summary: dict[str, Any]) -> dict[str, Any]:
    keys = ("success_rate", "time_mean_all", "time_std_all", "time_mean_success", "time_std_success")
    return {k: summary[k] for k in keys}


def log_eval(logger: RunLogger, summary: dict[str, Any], episode: int) -> None:
    for key, value in headline(summary).items():
        if value is not None:
            logger.log_scalar(f"eval/{key}", value, step=episode)
    time = summary["time_mean_all"]
    logger.note(f"episode {episode}: test protocol SR {100 * summary['success_rate']:.0f} %, ET {time:.2f} s")
