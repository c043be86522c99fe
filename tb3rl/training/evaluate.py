"""The paper's test protocol: fixed goals, N trials each in order, epsilon 0.1, dropout off.

All trials run at once as one batch of environments (each trial is an independent episode
from the start pose, so batching changes nothing but the wall-clock time).
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from omegaconf import OmegaConf, open_dict
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp
from torchrl.modules import EGreedyModule

from tb3rl.analysis.runs import EVALUATIONS, find_runs
from tb3rl.config import AlgoConfig, NetworkConfig, check_actor_critic
from tb3rl.envs.config import EnvConfig, env_config_from
from tb3rl.envs.nav_env import NavEnv
from tb3rl.envs.render import plot_trajectories, save_trial_gif
from tb3rl.errors import ConfigError
from tb3rl.files import read_json, refuse_links, write_text_atomic
from tb3rl.training import actor_critic, factories
from tb3rl.training.checkpoint import POPULATION_FORMAT, SINGLE_RUN_FORMAT, CheckpointError, load_checkpoint
from tb3rl.training.results_schema import OUTCOMES
from tb3rl.training.run_folder import RESULTS_NAME, RunFolderError, write_json_atomic
from tb3rl.worlds import World, world_from_config


def _mean_std(values: Sequence[float]) -> tuple[float | None, float | None]:
    """Mean and population standard deviation (the paper's convention), None when empty."""
    if not values:
        return None, None
    mean = sum(values) / len(values)
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / len(values))


def summarise_trials(trials: Sequence[dict[str, Any]], goals: Sequence[Sequence[float]]) -> dict[str, Any]:
    """Success rate and episode time over all trials (failures included) and over successes."""
    times = [t["time"] for t in trials]
    success_times = [t["time"] for t in trials if t["outcome"] == "success"]
    mean_all, std_all = _mean_std(times)
    mean_success, std_success = _mean_std(success_times)
    per_goal = []
    for index, goal in enumerate(goals):
        mine = [t for t in trials if t["goal_index"] == index]
        won = [t["time"] for t in mine if t["outcome"] == "success"]
        per_goal.append(
            {
                "goal": list(goal),
                "trials": len(mine),
                "successes": len(won),
                "success_rate": len(won) / len(mine) if mine else None,
                "time_mean_all": _mean_std([t["time"] for t in mine])[0],
                "time_mean_success": _mean_std(won)[0],
                "outcomes": {o: sum(t["outcome"] == o for t in mine) for o in OUTCOMES},
            }
        )
    return {
        "trials": len(trials),
        "success_rate": len(success_times) / len(trials) if trials else None,
        "time_mean_all": mean_all,
        "time_std_all": std_all,
        "time_mean_success": mean_success,
        "time_std_success": std_success,
        "per_goal": per_goal,
    }


@torch.no_grad()
def play_protocol(
    actor: TensorDictModuleBase,
    world: World,
    env_config: EnvConfig,
    trials_per_goal: int,
    epsilon: float,
    seed: int,
    device: torch.device,
    record: bool = False,
) -> PlayedTrials:
    """The protocol's trials, played (``record``: with every pose and observation)."""
    goals = test_protocol_goals(world, trials_per_goal)
    env = NavEnv(world, env_config, num_envs=goals.shape[0], device=device, seed=seed, fixed_goals=goals)
    explore = EGreedyModule(env.action_spec_unbatched.to(device), eps_init=epsilon, eps_end=epsilon, device=device)
    was_training = actor.training
    actor.eval()  # dropout off, as the authors test
    fork_devices = [device] if device.type == "cuda" else []
    try:
        with torch.random.fork_rng(devices=fork_devices), set_exploration_type(ExplorationType.RANDOM):
            torch.manual_seed(seed)
            return play_trials(env, lambda td: explore(actor(td)), env_config.max_steps, record)
    finally:
        actor.train(was_training)


def test_protocol_goals(world: World, trials_per_goal: int) -> torch.Tensor:
    """The protocol's goal of every trial: each test goal ``trials_per_goal`` times, in order."""
    return torch.tensor(world.test_goals, dtype=torch.float32).repeat_interleave(trials_per_goal, 0)


@dataclass
class PlayedTrials:
    outcome: list[str]  # success | collision | timeout, per trial
    end_time: list[float]  # simulated seconds
    end_step: list[int]
    path: torch.Tensor  # [trials, T + 1, 2] x/y
    start_clock: list[float]  # the moving obstacles' clock at each trial's start (s; 0 in a static world)
    poses: torch.Tensor | None = None  # [trials, T + 1, 3] x/y/yaw, when recorded (for videos)
    observations: torch.Tensor | None = None  # [trials, T + 1, the history's size], when recorded
    clocks: torch.Tensor | None = None  # [trials, T + 1] obstacle clocks (s), when recorded

    def rows(self, start: int, stop: int) -> PlayedTrials:
        """Trials ``start:stop`` (one member's share of a population's batch)."""
        s = slice(start, stop)
        return PlayedTrials(self.outcome[s], self.end_time[s], self.end_step[s], self.path[s], self.start_clock[s])


@torch.no_grad()
def play_trials(
    env: NavEnv, policy: Callable[[TensorDictBase], TensorDictBase], max_steps: int, record: bool = False
) -> PlayedTrials:
    """Every environment of ``env`` is one trial from the start pose, played until all have ended;
    ``record`` also keeps every pose and observation (what a video draws)."""
    num_trials = env.batch_size[0]
    active = torch.ones(num_trials, dtype=torch.bool, device=env.device)
    outcome = ["timeout"] * num_trials
    end_time = [0.0] * num_trials
    end_step = [max_steps] * num_trials
    td = env.reset()
    start_clock = env.task.sim.obstacle_clock.tolist()
    poses = [td["pose"].cpu()]
    observations = [td["observation"].cpu()] if record else []
    clocks = [env.task.sim.obstacle_clock.cpu().clone()] if record else []
    for step in range(1, max_steps + 1):
        td = env.step(policy(td))
        after = td["next"]
        poses.append(after["pose"].cpu())
        if record:
            observations.append(after["observation"].cpu())
            clocks.append(env.task.sim.obstacle_clock.cpu().clone())
        ended = active & after["done"].squeeze(-1)
        for i in ended.nonzero().squeeze(-1).tolist():
            if bool(after["success"][i]):
                outcome[i] = "success"
            elif bool(after["collision"][i]):
                outcome[i] = "collision"
            end_time[i] = float(after["sim_time"][i])
            end_step[i] = step
        active &= ~ended
        if not active.any():
            break
        td = step_mdp(td)
    path = torch.stack(poses, 1)
    recorded = (path, torch.stack(observations, 1), torch.stack(clocks, 1)) if record else (None, None, None)
    return PlayedTrials(outcome, end_time, end_step, path[..., :2], start_clock, *recorded)


def summarise_protocol(
    played: PlayedTrials, world: World, trials_per_goal: int, epsilon: float
) -> tuple[dict[str, Any], list[list[list[float]]]]:
    """(summary with per-trial outcomes, per-trial x/y trajectories) of one agent's trials."""
    trials = [
        {"goal_index": i // trials_per_goal, "outcome": o, "time": t}
        for i, (o, t) in enumerate(zip(played.outcome, played.end_time, strict=True))
    ]
    if world.moving:  # where the cylinders were: the failure analysis places them at a trial's end
        for trial, clock in zip(trials, played.start_clock, strict=True):
            trial["obstacle_clock"] = clock
    trajectories = [played.path[i, : step + 1].round(decimals=3).tolist() for i, step in enumerate(played.end_step)]
    summary = summarise_trials(trials, world.test_goals)
    summary.update({"epsilon": epsilon, "trials_per_goal": trials_per_goal, "trial_outcomes": trials})
    return summary, trajectories


def save_evaluation(
    out_dir: Path,
    results: dict[str, Any],
    trajectories: list,
    world: World,
    label: str,
    save_trajectories: bool,
    goal_radius: float | None = None,
) -> None:
    """Write the trajectories, their picture (the paper's Figure 5) and, last and atomically,
    ``results.json`` to ``out_dir``: a folder with results holds everything else too."""
    out_dir.mkdir(parents=True, exist_ok=True)
    if save_trajectories:
        write_text_atomic(out_dir / "trajectories.json", json.dumps(trajectories))
    summary = results["eval"]
    plot_trajectories(
        world,
        [torch.tensor(t).numpy() for t in trajectories],
        out_dir / "test_trajectories.png",
        [t["outcome"] for t in summary["trial_outcomes"]],
        title=f"{label}: {100 * summary['success_rate']:.0f} % success",
        goal_radius=goal_radius,
    )
    write_json_atomic(out_dir / RESULTS_NAME, results)


def one_line_summary(results: dict[str, Any], where: Path) -> str:
    ev = results["eval"]
    # an evaluation's own seed draws its test protocol's random actions; the run's seed trained it
    seed = f"evaluation seed {results['seed']}" if "trained_in" in results else f"seed {results['seed']}"
    return (
        f"{results['algo']} on {results['world']} ({seed}): SR {100 * ev['success_rate']:.0f} %, "
        f"ET {ev['time_mean_all']:.2f} +- {ev['time_std_all']:.2f} s over all trials -> {where}"
    )


@dataclass
class LoadedAgent:
    """What a checkpoint (a population member's, or the former single trainer's) holds for using the
    agent: the greedy actor and its settings."""

    actor: Any  # a TorchRL QValueActor
    trained: Any  # the training run's config (OmegaConf), network and algo completed from the schema
    env_config: EnvConfig
    counters: dict[str, int]
    world: World  # the world it was trained in


def load_actor(checkpoint: Path, device: torch.device) -> LoadedAgent:
    """Load a checkpoint (weights only) and rebuild its actor in the network layout it was trained with."""
    state = load_checkpoint(
        checkpoint, device, required=("config", "actor", "counters"), formats=(POPULATION_FORMAT, SINGLE_RUN_FORMAT)
    )
    trained = OmegaConf.create(state["config"])
    env_config = env_config_from(trained)
    world = world_from_config(trained.world)
    env = NavEnv(world, env_config, num_envs=1, device=device)
    # a checkpoint written before a network or algorithm setting existed has that setting's schema default
    trained.network = OmegaConf.merge(OmegaConf.structured(NetworkConfig), trained.network)
    trained.algo = OmegaConf.merge(OmegaConf.structured(AlgoConfig), trained.algo)
    _refuse_unbuildable_actor_critic(trained, checkpoint)
    _refuse_oversized_network(trained, env, state["actor"], checkpoint)
    if trained.algo.actor_critic.loss:
        actor = actor_critic.make_greedy_actor(trained.algo, trained.network, env, device)
    else:
        actor = factories.make_actor(trained.network, env, device, trained.algo)
    try:
        actor.load_state_dict(state["actor"])
    except (RuntimeError, KeyError, TypeError) as error:
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise CheckpointError(f"checkpoint '{checkpoint}' does not fit its own network config ({reason})") from None
    return LoadedAgent(actor, trained, env_config, state["counters"], world)


def _refuse_unbuildable_actor_critic(trained: Any, checkpoint: Path) -> None:
    """An actor-critic config the trainer would refuse (an unknown loss, the wrong kind of actions) is refused
    here too, without quoting it: building its actor would fail on the spec instead."""
    if trained.algo.actor_critic.loss is None:
        return
    try:
        check_actor_critic(trained)
    except (ConfigError, KeyError, AttributeError, TypeError):
        raise CheckpointError(
            f"checkpoint '{checkpoint}' does not fit its own network config (its actor-critic settings are not "
            "ones this version trains)"
        ) from None


def _refuse_oversized_network(trained: Any, env: NavEnv, weights: Any, checkpoint: Path) -> None:
    """A network config that needs more parameters than the checkpoint holds is refused before it is built:
    a crafted config could ask for gigabytes (``hidden_sizes: [65536, 65536]``) beside a few weights."""
    if trained.algo.actor_critic.loss:
        outputs = actor_critic.actor_outputs(trained.algo, env)
    else:
        outputs = env.action_spec_unbatched.n * (trained.algo.support.atoms if trained.algo.loss.distributional else 1)
    sizes = [env.observation_spec["observation"].shape[-1], *trained.network.hidden_sizes, outputs]
    needed = sum((a + 1) * b for a, b in itertools.pairwise(sizes))
    held = sum(t.numel() for t in weights.values() if isinstance(t, torch.Tensor)) if isinstance(weights, dict) else 0
    if needed > held:
        raise CheckpointError(
            f"checkpoint '{checkpoint}' does not fit its own network config (the config needs {needed} "
            f"parameters, the file holds {held})"
        )


def evaluate_checkpoint(cfg: Any, out_dir: Path) -> dict[str, Any]:
    """Rebuild the agent a checkpoint holds and run the test protocol in ``cfg.world``."""
    if cfg.checkpoint is None:
        raise RunFolderError("checkpoint: expected checkpoint=<run>/checkpoint.pt or runs=<sweep folder>")
    if (out_dir / "checkpoint.pt").exists() or (out_dir / RESULTS_NAME).exists():
        raise RunFolderError(f"out_dir '{out_dir}' already holds a run's results or checkpoint; choose another folder")
    refuse_links(out_dir)
    device = factories.resolve_device(cfg.device)
    agent = load_actor(Path(cfg.checkpoint), device)
    actor, trained, env_config = agent.actor, agent.trained, agent.env_config
    world = world_from_config(cfg.world if cfg.world is not None else trained.world)
    ev = cfg.eval
    played = play_protocol(actor, world, env_config, ev.trials_per_goal, ev.epsilon, cfg.seed, device, record=cfg.video)
    summary, trajectories = summarise_protocol(played, world, ev.trials_per_goal, ev.epsilon)
    if cfg.video:
        save_videos(played, world, ev.trials_per_goal, cfg.video_trials, out_dir / "video", env_config)
    results = {
        "algo": trained.algo.name,
        "world": world.name,
        "seed": cfg.seed,
        "checkpoint": str(cfg.checkpoint),
        "trained_in": agent.world.name,
        "counters": agent.counters,
        "eval": summary,
    }
    label = f"{trained.algo.name} on {world.name}"
    save_evaluation(out_dir, results, trajectories, world, label, cfg.eval.save_trajectories, env_config.goal_radius)
    print(one_line_summary(results, out_dir))
    return results


def save_videos(
    played: PlayedTrials, world: World, trials_per_goal: int, count: int, folder: Path, env_config: EnvConfig
) -> list[Path]:
    """Animate ``count`` recorded trials as GIFs, one goal after another (each goal's first trial,
    then its second, ...), in simulated real time."""
    goals = len(world.test_goals)
    order = [goal * trials_per_goal + k for k in range(trials_per_goal) for goal in range(goals)][:count]
    assert played.poses is not None and played.observations is not None and played.clocks is not None, (
        "play the trials with record=True"
    )
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for trial in order:
        steps = played.end_step[trial] + 1
        goal = world.test_goals[trial // trials_per_goal]
        path = folder / f"trial_{trial:03d}_goal{trial // trials_per_goal + 1}_{played.outcome[trial]}.gif"
        poses = played.poses[trial, :steps]
        observations = env_config.history.current(played.observations[trial, :steps])
        clocks = played.clocks[trial, :steps].tolist()
        save_trial_gif(world, poses, observations, goal, path, env_config.control_dt, env_config.goal_radius, clocks)
        written.append(path)
    return written


def evaluate_runs(cfg: Any) -> list[dict[str, Any]]:
    """``runs=<folder>``: the same evaluation of every training run's final network under a folder,
    each into ``<run>/evaluations/<label>/``; runs already evaluated under that label are skipped,
    so an interrupted pass continues where it stopped."""
    if cfg.checkpoint is not None:
        raise RunFolderError("checkpoint and runs: give one (a run's checkpoint.pt, or a folder of runs)")
    if not cfg.label or "/" in cfg.label or cfg.label.startswith("."):
        raise RunFolderError(f"label: '{cfg.label}' is not a folder name (expected a word such as greedy)")
    done = []
    for run in find_runs([Path(cfg.runs)]):
        refuse_links(run.path)  # its evaluations/ go inside it
        out_dir = run.path / EVALUATIONS / cfg.label
        if (out_dir / RESULTS_NAME).is_file():
            done.append(read_json(out_dir / RESULTS_NAME))
            continue
        one = OmegaConf.create(OmegaConf.to_container(cfg))
        with open_dict(one):
            one.checkpoint, one.runs = str(run.path / "checkpoint.pt"), None
        done.append(evaluate_checkpoint(one, out_dir))
    return done
