"""``train_population(cfgs)``: train P runs that differ only in seed (and DQN/DDQN) in lockstep.

The story: open each member's run folder (fresh, resumed or finished), group the unfinished ones
by progress, and for each group build one batched environment ([P x num_envs] robots), one learner
(``train.learner``: tb3rl.population.learner) and one collector; then collect, record, store, learn,
do the periodic work, and finish each member as its own budget runs out, handing the others over to
a smaller population. Each member writes its own run folder, which ``launch/report.py`` and
``launch/evaluate.py`` read.
"""

from __future__ import annotations

import gc
import json
import signal
import sys
import time
from collections import deque
from contextlib import ExitStack
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tqdm import tqdm

from tb3rl.config import ON_POLICY_LOSSES
from tb3rl.envs.config import env_config_from
from tb3rl.envs.nav_env import NavEnv
from tb3rl.errors import ConfigError
from tb3rl.numerics import invariance_warning
from tb3rl.population.learner import Learner
from tb3rl.population.loss_learner import LossModuleLearner
from tb3rl.population.memory import check_population_fits
from tb3rl.population.on_policy import PPOLearner
from tb3rl.population.replay import StackedPrioritizedReplay, StackedReplay, uniform
from tb3rl.population.stacked import StackedLearner, StackedQNetwork
from tb3rl.population.stacked_actor_critic import (
    StackedActorCriticLearner,
    StackedDiscreteSACLearner,
    StackedSACLearner,
)
from tb3rl.seeding import AGENT_STREAM, EVAL_STREAM, generators
from tb3rl.training import actor_critic, factories
from tb3rl.training.checkpoint import (
    POPULATION_FORMAT,
    CheckpointError,
    csv_row_counts,
    save_checkpoints,
    truncate_csv_files,
)
from tb3rl.training.episode_stats import EpisodeStatsAcrossResume
from tb3rl.training.evaluate import play_trials, summarise_protocol, test_protocol_goals
from tb3rl.training.lifecycle import (
    CHECKPOINT_NAME,
    NO_BUFFER_NOTE,
    FinishedRun,
    budget_text,
    check_budget,
    checkpoint_to_resume,
    headline,
    log_episodes,
    log_eval,
    next_multiple,
    refuse_stray_results,
    scaled_budget,
    start_state,
    write_run_folder,
)
from tb3rl.training.loggers import RunLogger
from tb3rl.training.nstep import STEPS_KEY, LockstepNStepWindow
from tb3rl.training.run_folder import exclusive, note, note_interrupted, read_results, write_hydra_files
from tb3rl.worlds import world_from_config

MEMBER_KEYS = (
    "config",
    "actor",
    "network",
    "target",
    "optimizer",
    "epsilon",
    "updates",
    "update_credit",
    "counters",
    "recent_success",
    "periodic_eval",
    "generator",
    "task",
    "buffer",
    "csv_rows",
)
# the stacked actor-critics with an update of their own (TD3's and DDPG's is StackedActorCriticLearner's)
STACKED_LEARNERS = {"sac": StackedSACLearner, "sac_discrete": StackedDiscreteSACLearner}

# what may differ between the members of one population: everything else is shared arithmetic
MEMBER_KEYS_IN_CONFIG = ("seed", "run_dir", "resume", "train.start_from", "algo.name", "algo.loss.double_dqn")


def population_key(cfg: DictConfig) -> str:
    """Jobs with equal keys can train in one population (their configs differ only in seed and DQN/DDQN)."""
    config = OmegaConf.to_container(cfg, resolve=True)
    for dotted in MEMBER_KEYS_IN_CONFIG:
        *parents, leaf = dotted.split(".")
        node = config
        for part in parents:
            node = node[part]
        node.pop(leaf, None)
    return json.dumps(config, sort_keys=True)


def steps_per_batch(cfg: DictConfig) -> int:
    """Environment steps a collector batch holds: ``train.frames_per_batch`` (whole steps of every
    environment, tb3rl.config.check_run_config) over ``train.num_envs``."""
    return (cfg.train.frames_per_batch or cfg.train.num_envs) // cfg.train.num_envs


# ---------------------------------------------------------------------------------------- members


@dataclass(eq=False)  # compared by identity: members.index() must not compare whole configs
class Member:
    """One run of the population: its config, folder, counters and what it logged."""

    cfg: DictConfig
    run_dir: Path
    counters: dict[str, int] = field(default_factory=lambda: {"frames": 0, "episodes": 0, "updates": 0})
    recent_success: deque = field(default_factory=lambda: deque(maxlen=100))
    periodic_eval: list[dict[str, Any]] = field(default_factory=list)
    eval_seconds: list[dict[str, float]] = field(default_factory=list)
    state: dict[str, Any] | None = None  # the checkpoint it resumes from
    start: dict[str, Any] | None = None  # a fresh run's train.start_from: the checkpoint its agent continues
    result: dict[str, Any] | None = None  # set once finished
    active: bool = True
    reached_target: bool = False  # a periodic evaluation reached train.stop_at_success_rate
    logger: RunLogger | None = None
    next_eval: int | None = None
    next_checkpoint: int | None = None
    next_log: int | None = None

    @property
    def checkpoint_path(self) -> Path:
        return self.run_dir / CHECKPOINT_NAME

    @property
    def csv_dir(self) -> Path:
        return self.run_dir / "csv" / "scalars"

    def __post_init__(self) -> None:
        self.budget = scaled_budget(self.cfg)  # (episodes, frames), read once: the loop asks every step

    def budget_left(self) -> bool:
        episodes, frames = self.budget
        if episodes is not None and self.counters["episodes"] >= episodes:
            return False
        return not (frames is not None and self.counters["frames"] >= frames)


def open_member(cfg: DictConfig) -> Member:
    """Check a member's config and folder; load its checkpoint if it resumes; note if it is finished."""
    check_budget(cfg)  # every range and joint check, the environment's included
    if not cfg.run_dir:
        raise ConfigError("run_dir: a population member needs its own run folder")
    member = Member(cfg, Path(cfg.run_dir))
    path = member.checkpoint_path
    refuse_stray_results(member.run_dir, path)
    state = checkpoint_to_resume(cfg, member.run_dir, path, MEMBER_KEYS, (POPULATION_FORMAT,))
    if state is None:
        if cfg.train.start_from:
            member.start = start_state(cfg, MEMBER_KEYS, (POPULATION_FORMAT,))
        return member
    finished = read_results(member.run_dir)
    if finished is not None:
        print(f"{member.run_dir} already finished; not training again (delete results.json to re-evaluate)")
        member.result = {"run_dir": str(member.run_dir), **headline(finished["eval"])}
        member.active = False
        return member
    member.state = state
    member.counters = dict(state["counters"])
    member.recent_success.extend(state["recent_success"])
    member.periodic_eval = list(state["periodic_eval"])
    return member


def drop_stale_logs(member: Member) -> None:
    """A fresh start in a folder holding CSV rows of an attempt killed before its first checkpoint: those
    rows describe frames this run trains again, so they go (appended to, episodes would repeat)."""
    if member.csv_dir.is_dir() and any(count for count in csv_row_counts(member.csv_dir).values()):
        truncate_csv_files(member.csv_dir, {})
        note(member.run_dir, "the CSV rows of an earlier attempt without a checkpoint were dropped")


# ---------------------------------------------------------------------------------------- the policy


class PopulationPolicy(TensorDictModuleBase):
    """Epsilon-greedy acting of every member on its own robots, with its own random draws (uniformly random
    actions before ``train.random_frames``; an actor-critic's epsilon is 0, its actor explores)."""

    in_keys = ["observation"]  # noqa: RUF012 (TensorDictModuleBase reads these class attributes)
    out_keys = ["action"]  # noqa: RUF012

    def __init__(self, population: Population) -> None:
        super().__init__()
        self.population = population

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        pop = self.population
        observation = td["observation"].view(pop.size, pop.num_envs, -1)
        hidden = pop.learner.acting_draws
        draws = uniform(pop.agent_streams, (pop.num_envs, hidden + 1 + pop.random_draws), pop.device)
        with torch.no_grad():
            greedy = pop.learner.acting_actions(observation, draws[..., :hidden])
        explore = draws[..., hidden] < pop.learner.epsilon[:, None]
        if pop.members[0].counters["frames"] < pop.train_cfg.random_frames:  # members at equal frames
            explore = torch.ones_like(explore)
        td.set("action", pop.mix_random(explore, draws[..., hidden + 1 :], greedy))
        return td


# ---------------------------------------------------------------------------------------- the population


@dataclass
class Session:
    """What a smaller population carries on from the one that handed its members over."""

    started: float  # perf_counter at the first population's first step: timing.json's seconds
    frames_at_start: int
    seeds: list[int]  # the members it began with, for timing.json


class Population:
    """P members at equal progress: one environment batch, one learner, one collector."""

    def __init__(self, members: list[Member], session: Session | None = None) -> None:
        """``session``: set when ``members`` come handed over (their state in memory) from a larger one."""
        cfg = members[0].cfg
        self.members, self.cfg, self.session = members, cfg, session
        # plain dataclasses for the loop: an OmegaConf attribute read costs microseconds, several a step
        self.train_cfg, self.algo = OmegaConf.to_object(cfg.train), OmegaConf.to_object(cfg.algo)
        self.size, self.num_envs, self.steps = len(members), cfg.train.num_envs, steps_per_batch(cfg)
        self.device = factories.resolve_device(cfg.device)
        check_population_fits(cfg, self.size, self.device)
        if cfg.train.torch_threads:
            torch.set_num_threads(cfg.train.torch_threads)
        # Adam moments of dead ReLU units decay into subnormal floats, which made its step many times
        # slower (benchmarks/README.md); flushed to zero they stay exact zeros: the same arithmetic otherwise
        torch.set_flush_denormal(True)
        self.world = world_from_config(cfg.world)
        self.env_config = env_config_from(cfg)
        seeds = [m.cfg.seed for m in members]
        nav = NavEnv(
            self.world,
            self.env_config,
            self.size * self.num_envs,
            self.device,
            seeds,
            trace_keys=False,
            check_actions=False,
        )
        self.nav_env, self.env = nav, factories.with_episode_stats(nav)
        self.agent_streams = generators(seeds, AGENT_STREAM, self.device)
        self.learner = self._make_learner()
        self.batch_size = cfg.replay_buffer.batch_size
        self.replay = self._stacked_replay()
        n_step = cfg.algo.n_step
        self.n_step = LockstepNStepWindow(n_step, cfg.algo.gamma, factories.TRANSITION_KEYS) if n_step > 1 else None
        self.update_credit = 0.0
        self.episode_stats = EpisodeStatsAcrossResume()
        self.last_loss = torch.full((self.size,), float("nan"))
        self._window = (time.perf_counter(), members[0].counters["frames"])  # (time, frames) of the last log
        agent_states = [m.state["generator"] for m in members] if members[0].state is not None else None
        if agent_states is not None:  # before the collector, whose first reset must re-emit the episodes
            self._load_members()
        elif members[0].start is not None:
            agent_states = [m.start["generator"] for m in members]
            self._start_agents([m.start for m in members])
        self.collector = factories.make_collector(
            self.env, PopulationPolicy(self), self.size * self.num_envs * self.steps, self.device, trust_policy=True
        )
        if agent_states is not None:  # again after it: building it may run the policy
            for stream, state in zip(self.agent_streams, agent_states, strict=True):
                stream.set_state(state)
        for member in members:
            self._start_logging(member)

    @property
    def random_draws(self) -> int:
        """Uniform draws a random action takes: one a command (an index is one)."""
        return len(self.env_config.command_bounds[0]) if self.env_config.continuous else 1

    def mix_random(self, explore: torch.Tensor, draws: torch.Tensor, greedy: torch.Tensor) -> torch.Tensor:
        """[P, E] (or [M, T]) actions, flat as the environment takes them: a uniformly random action where
        ``explore``, from ``draws`` [..., random_draws] uniform in [0, 1): an index, or a command in range."""
        if self.env_config.continuous:
            low, high = (torch.tensor(b, device=draws.device) for b in self.env_config.command_bounds)
            random = low + draws * (high - low)
            return torch.where(explore[..., None], random, greedy).reshape(-1, low.numel())
        actions = len(self.env_config.angular_velocities)
        random = (draws[..., 0] * actions).long().clamp_max(actions - 1)
        return torch.where(explore, random, greedy).reshape(-1)

    def _make_learner(self) -> Learner:
        """``train.learner``'s learner (tb3rl.population.learner): the members' networks, targets,
        optimisers and epsilon, each member's initial weights drawn as a run alone draws them."""
        optim, exploration = OmegaConf.to_object(self.cfg.optim), OmegaConf.to_object(self.cfg.exploration)
        if self.train_cfg.learner == "torchrl" or self.algo.actor_critic.loss:
            make = actor_critic.make_parts if self.algo.actor_critic.loss else factories.make_q_parts
            parts = []
            for member in self.members:
                torch.manual_seed(member.cfg.seed)
                parts.append(make(member.cfg.algo, self.cfg.network, optim, self.env, self.device))
            if self.algo.actor_critic.loss in ON_POLICY_LOSSES:
                epochs = self.algo.actor_critic.epochs
                return PPOLearner(parts, self.cfg.network, optim, exploration, self.agent_streams, epochs)
            if self.train_cfg.learner == "torchrl":
                return LossModuleLearner(parts, self.cfg.network, optim, exploration, self.agent_streams)
            space = self.env.action_spec_unbatched.to(self.device).space
            bounds = (space.low, space.high) if self.env_config.continuous else None
            activation = factories.activation_class(self.cfg.network.activation)
            stacked = STACKED_LEARNERS.get(self.algo.actor_critic.loss, StackedActorCriticLearner)
            learner = stacked(parts, self.algo, optim, exploration, self.agent_streams, activation, bounds)
            for network in (learner.actor, learner.critics[0]):  # the critics share one shape
                self._warn_unless_invariant(network)
            return learner
        template = factories.make_actor(self.cfg.network, self.env, self.device, self.cfg.algo)  # one member's layout
        network = self._stacked_network(self.nav_env.observation_spec["observation"].shape[-1])
        # C51's loss selects the next action with the online network too: three forwards, as DDQN's
        double = [bool(m.cfg.algo.loss.double_dqn or m.cfg.algo.loss.distributional) for m in self.members]
        double = torch.tensor(double, device=self.device)
        noise = self.agent_streams if network.noisy else ()
        return StackedLearner(network, double, self.algo, optim, exploration, noise, self._support(), template)

    def _stacked_replay(self) -> StackedReplay | StackedPrioritizedReplay:
        """One replay per member, stored together: uniform, or prioritised with each member's sampler."""
        replay = self.cfg.replay_buffer
        if replay.prioritized:
            return StackedPrioritizedReplay(replay.capacity, self.device, replay.alpha, replay.beta, self.agent_streams)
        return StackedReplay(replay.capacity, self.size, self.device)

    def _support(self) -> torch.Tensor | None:
        """C51's atoms, as factories.make_actor lays them; None for Q-values."""
        algo = self.cfg.algo
        if not algo.loss.distributional:
            return None
        return torch.linspace(algo.support.v_min, algo.support.v_max, algo.support.atoms, device=self.device)

    def _stacked_network(self, num_inputs: int) -> StackedQNetwork:
        """Each member's initial weights are drawn as a single run draws them (global seed, then the MLP)."""
        algo, networks = self.cfg.algo, []
        atoms = algo.support.atoms if algo.loss.distributional else 0
        actions = len(self.env_config.angular_velocities)
        for member in self.members:
            torch.manual_seed(member.cfg.seed)
            networks.append(factories.make_q_network(self.cfg.network, num_inputs, actions, atoms))
        activation = factories.activation_class(self.cfg.network.activation)
        network = self.cfg.network
        stacked = StackedQNetwork(networks, activation, network.dropout, network.head).to(self.device)
        self._warn_unless_invariant(stacked)
        return stacked

    def _warn_unless_invariant(self, network: StackedQNetwork) -> None:
        """One line on stderr where the BLAS paths tb3rl.numerics pins would make a member's numbers depend on
        its mates at this network's shapes on this CPU."""
        if self.device.type != "cpu":
            return
        sizes = (network.in_rows[0] - 1, *(w.shape[-1] for w in network.layer_weights()))
        warning = invariance_warning(sizes, self.cfg.replay_buffer.batch_size, self.size)
        if warning:
            print(warning, file=sys.stderr)

    def _start_logging(self, member: Member) -> None:
        member.logger = RunLogger(member.run_dir, self.cfg.logger)
        seeds = [m.cfg.seed for m in self.members]
        member.logger.note(
            f"{member.cfg.algo.name} on {self.world.name}, seed {member.cfg.seed}: {budget_text(member.cfg)} from "
            f"episode {member.counters['episodes']}, population trainer ({len(seeds)} members, seeds {seeds})"
        )
        train = self.cfg.train
        member.next_eval = next_multiple(member.counters["episodes"], train.eval_every_episodes)
        member.next_checkpoint = next_multiple(member.counters["episodes"], train.checkpoint_every_episodes)
        member.next_log = next_multiple(member.counters["frames"], train.log_every_frames)

    # ------------------------------------------------------------------ the loop

    def run(self) -> tuple[list[Member], Session]:
        """Train until every member's budget ends, or until some end and the rest are handed over:
        the members still training (their state in memory) and the session, for a smaller population."""
        if self.session is None:
            seeds = [m.cfg.seed for m in self.members]
            self.session = Session(time.perf_counter(), self.members[0].counters["frames"], seeds)
        batches = iter(self.collector)
        progress = self._progress_bar()
        try:
            while True:  # checked first: a member resumed at the end of its budget takes no step
                finishing = [m for m in self.active_members() if m.reached_target or not m.budget_left()]
                if finishing:
                    if len(finishing) == len(self.active_members()):
                        progress.close()  # before the last results line
                    self.finish(finishing)
                    if self.active_members():
                        return self.hand_over(), self.session
                if not self.active_members():
                    break
                batch = next(batches).reshape(self.size, self.num_envs, self.steps)
                for step in range(self.steps):
                    self.take_step(batch[..., step])
                self.learn()
                self.periodic_work(self.session.started)
                progress.update(self._progress_count(progress) - progress.n)
        finally:
            progress.close()
            self.collector.shutdown()
        return [], self.session

    def take_step(self, data: TensorDictBase) -> None:
        """One collected step [P, E]: its finished episodes logged (and the targets their ends copy), stored."""
        ended = self.record_episodes(data)
        if ended and self.algo.target_update.copy_on_episode_end:
            self.learner.copy_targets(torch.tensor(ended, device=self.device))
        self.store(data)
        for member in self.active_members():
            member.counters["frames"] += self.num_envs

    def hand_over(self) -> list[Member]:
        """The members still training, each holding its whole state (replay included) in memory.

        A finished member would otherwise cost its share of every step until the last one ends; in a
        population of the rest each goes on exactly as here (a member does not depend on its mates).
        """
        active, sim = self.active_members(), self.nav_env.task.sim
        for member in active:
            p = self.members.index(member)
            member.state = self.member_state(p, with_buffer=True)
            member.state["live_sim"] = sim.live_rows(slice(p * self.num_envs, (p + 1) * self.num_envs))
        return active

    def store(self, data: TensorDictBase) -> None:
        """The collected step [P, E] into the replay: as it is, or as the n-step transitions it completes."""
        rows = data.select(*factories.TRANSITION_KEYS)
        if self.n_step is not None:
            rows = self.n_step.push(rows)
            if rows is None:
                return
        self.replay.extend(rows.transpose(0, 1))

    def _progress_bar(self) -> tqdm:
        """``train.progress``: the slowest member's episodes (or frames) against the budget."""
        episodes, frames = self.members[0].budget
        self._progress_key = "episodes" if episodes is not None else "frames"
        bar = tqdm(
            total=episodes if episodes is not None else frames,
            unit="ep" if episodes is not None else "frame",
            disable=not self.train_cfg.progress,
            dynamic_ncols=True,
        )
        bar.update(self._progress_count(bar))
        return bar

    def _progress_count(self, bar: tqdm) -> int:
        active = self.active_members()
        return min(m.counters[self._progress_key] for m in active) if active else bar.total

    def active_members(self) -> list[Member]:
        return [m for m in self.members if m.active]

    def record_episodes(self, data: TensorDictBase) -> list[int]:
        """Log each active member's finished episodes; the members whose episode ended. The one host read
        a step that training needs (episode budgets decide when a member stops): the [P] mask as a list."""
        following = self.episode_stats.complete(data["next"])
        done = following["done"].squeeze(-1)  # [P, E]
        ended = [p for p, any_done in enumerate(done.any(1).tolist()) if any_done and self.members[p].active]
        for p in ended:
            member = self.members[p]
            log_episodes(following[p][done[p]], member.counters, member.recent_success, member.logger)
        return ended

    def learn(self) -> None:
        """The updates one collector batch buys (updates_per_frame per transition), all members at once."""
        train = self.train_cfg
        if self.learner.on_policy:
            self._rollout_updates()
            return
        if self.replay.size < train.learning_starts:
            return
        self.update_credit += self.steps * self.num_envs * train.updates_per_frame
        count = int(self.update_credit)
        self.update_credit -= count
        if count == 0:
            return
        if isinstance(self.replay, StackedPrioritizedReplay):
            self._prioritised_updates(count)
        else:
            self._uniform_updates(count)
        for member in self.active_members():
            member.counters["updates"] += count
        self.learner.step_epsilon(count)

    def _uniform_updates(self, count: int) -> None:
        """One draw of count x batch rows split in count: the buffer does not change in between."""
        size = self.batch_size
        batches = self.replay.sample(self.agent_streams, count * size).reshape(self.size, count, size)
        keep = self.learner.dropout_masks(self.agent_streams, count, size)
        for k in range(count):
            self.last_loss = self.learner.update(batches[:, k], None if keep is None else keep[:, :, k])

    def _rollout_updates(self) -> None:
        """PPO: a full rollout (the buffer, filled in whole collector batches) trains every member, then is
        emptied."""
        if self.replay.size < self.replay.capacity:
            return
        assert isinstance(self.learner, PPOLearner)
        self.last_loss, count = self.learner.learn_rollout(self.replay.in_order(self.num_envs), self.batch_size)
        self.replay.clear()
        for member in self.active_members():
            member.counters["updates"] += count

    def _prioritised_updates(self, count: int) -> None:
        """One batch at a time: each draw reads the priorities the previous update wrote."""
        assert isinstance(self.replay, StackedPrioritizedReplay)
        for _ in range(count):
            batch, index, weights = self.replay.sample_weighted(self.batch_size)
            keep = self.learner.dropout_masks(self.agent_streams, 1, self.batch_size)
            self.last_loss = self.learner.update(batch, None if keep is None else keep[:, :, 0], weights)
            self.replay.update_priorities(index, self.learner.priorities)

    # ------------------------------------------------------------------ periodic work

    def periodic_work(self, started: float) -> None:
        """Log (every log_every_frames), evaluate (every eval_every_episodes, each member by its own
        episodes) and checkpoint (every checkpoint_every_episodes of the member furthest on: all at once,
        so the members of a group resume at equal progress)."""
        train, active = self.train_cfg, self.active_members()
        logged = False
        for member in active:
            if member.counters["frames"] >= member.next_log:
                member.next_log = next_multiple(member.counters["frames"], train.log_every_frames)
                self._log(member)
                logged = True
        if logged:
            self._window = (time.perf_counter(), active[0].counters["frames"])
        due = [m for m in active if m.next_eval is not None and m.counters["episodes"] >= m.next_eval]
        if due:
            summaries = self.evaluate(due, [m.counters["episodes"] for m in due])
            for member, (summary, _) in zip(due, summaries, strict=True):
                episodes = member.counters["episodes"]
                member.next_eval = next_multiple(episodes, train.eval_every_episodes)
                log_eval(member.logger, summary, episodes)
                member.periodic_eval.append({"episode": episodes, **headline(summary)})
                member.eval_seconds.append(
                    {
                        "episode": episodes,
                        "seconds": time.perf_counter() - started,
                        "success_rate": summary["success_rate"],
                    }
                )
                target = train.stop_at_success_rate
                if target is not None and summary["success_rate"] >= target:
                    member.reached_target = True
        if any(m.next_checkpoint is not None and m.counters["episodes"] >= m.next_checkpoint for m in active):
            for member in active:
                member.next_checkpoint = next_multiple(member.counters["episodes"], train.checkpoint_every_episodes)
            self.save(active)

    def _log(self, member: Member) -> None:
        p, frames, logger = self.members.index(member), member.counters["frames"], member.logger
        now = time.perf_counter()
        rate = (frames - self._window[1]) / max(now - self._window[0], 1e-9) if self._window[1] < frames else 0.0
        logger.log_scalar("train/epsilon", float(self.learner.epsilon[p]), step=frames)
        logger.log_scalar("train/steps_per_second", rate, step=frames)  # this member's; x P for the process
        logger.log_scalar("loss/td", float(self.last_loss[p]), step=frames)

    # ------------------------------------------------------------------ evaluation

    @torch.no_grad()
    def evaluate(self, members: list[Member], seed_offsets: list[int]) -> list[tuple[dict[str, Any], list]]:
        """The paper's test protocol for several members at once: one batch of M x trials robots."""
        ev = self.cfg.eval
        goals = test_protocol_goals(self.world, ev.trials_per_goal)
        trials = goals.shape[0]
        seeds = [m.cfg.seed + offset for m, offset in zip(members, seed_offsets, strict=True)]
        env = NavEnv(
            self.world,
            self.env_config,
            len(members) * trials,
            self.device,
            seeds,
            goals.repeat(len(members), 1),
            check_actions=False,
        )
        index = torch.tensor([self.members.index(m) for m in members], device=self.device)
        streams = generators(seeds, EVAL_STREAM, self.device)

        def policy(td: TensorDictBase) -> TensorDictBase:
            observation = td["observation"].view(len(members), trials, -1)
            greedy = self.learner.greedy_actions(observation, index)
            draws = uniform(streams, (trials, 1 + self.random_draws), self.device)
            return td.set("action", self.mix_random(draws[..., 0] < ev.epsilon, draws[..., 1:], greedy))

        played = play_trials(env, policy, self.env_config.max_steps)
        return [
            summarise_protocol(played.rows(i * trials, (i + 1) * trials), self.world, ev.trials_per_goal, ev.epsilon)
            for i in range(len(members))
        ]

    def finish(self, members: list[Member]) -> None:
        """Checkpoint, evaluate by the paper's protocol and write the run folder of members whose budget ended."""
        assert self.session is not None  # set by run()
        started, frames_at_start = self.session.started, self.session.frames_at_start
        self.save(members)
        for member, (summary, trajectories) in zip(members, self.evaluate(members, [1] * len(members)), strict=True):
            member.active = False
            if not member.periodic_eval or member.periodic_eval[-1]["episode"] != member.counters["episodes"]:
                log_eval(member.logger, summary, member.counters["episodes"])
            timing = {
                "train_seconds_this_session": time.perf_counter() - started,
                "frames_this_session": member.counters["frames"] - frames_at_start,
                "device": str(self.device),
                "population": self.session.seeds,
                "periodic_eval": member.eval_seconds,
            }
            finished = FinishedRun(
                member.cfg, self.world, member.counters, list(member.recent_success), member.periodic_eval, timing
            )
            member.result = write_run_folder(member.run_dir, finished, summary, trajectories)

    # ------------------------------------------------------------------ checkpoints: one file per member

    def save(self, members: list[Member]) -> None:
        """The members' checkpoints as one set: a kill while writing keeps the previous set (equal progress)."""
        states = [(m.checkpoint_path, partial(self.member_state, self.members.index(m))) for m in members]
        save_checkpoints(states, POPULATION_FORMAT)

    def member_state(self, p: int, with_buffer: bool = False) -> dict[str, Any]:
        """Member p's checkpoint; its replay too where ``train.checkpoint_buffer`` or ``with_buffer`` asks, and
        always an on-policy learner's rollout (small, and what the next update trains on)."""
        member = self.members[p]
        buffer = self.train_cfg.checkpoint_buffer or with_buffer or self.learner.on_policy
        return {
            "config": OmegaConf.to_container(member.cfg, resolve=True),
            "actor": self.learner.actor_state(p),  # what launch/evaluate.py loads
            **self.learner.member_state(p),
            "update_credit": self.update_credit,
            "last_loss": float(self.last_loss[p]),  # what the next log shows if no update comes before it
            "counters": dict(member.counters),
            "recent_success": list(member.recent_success),
            "periodic_eval": member.periodic_eval,
            "generator": self.agent_streams[p].get_state(),
            "task": self._task_block(p),
            "buffer": self.replay.member_state(p) if buffer else None,
            "n_step": self.n_step.member_state(p) if self.n_step is not None else None,
            "episodes_in_flight": self.episode_stats.in_flight(slice(p * self.num_envs, (p + 1) * self.num_envs)),
            "csv_rows": csv_row_counts(member.csv_dir) if member.csv_dir.exists() else {},
        }

    def _task_block(self, p: int) -> dict[str, Any]:
        """Member p's robots: its stream, simulator rows (torch backend: robots on the last dim), goals, steps."""
        task, rows = self.nav_env.task, slice(p * self.num_envs, (p + 1) * self.num_envs)
        return {
            "generator": task.generators[p].get_state(),
            "sim": {k: v[..., rows].clone() for k, v in task.sim.state_dict().items()},
            "goal": task.goal[rows].clone(),
            "steps": task.steps[rows].clone(),
            "last": {name: value[rows].clone() for name, value in vars(task.last).items()},
        }

    def _load_members(self) -> None:
        states = [m.state for m in self.members]
        try:
            self._load_states(states)
        except (KeyError, RuntimeError, ValueError, TypeError, IndexError) as error:
            reason = str(error).splitlines()[0] if str(error) else type(error).__name__
            paths = ", ".join(str(m.checkpoint_path) for m in self.members)
            raise CheckpointError(f"checkpoints {paths} do not fit this population ({reason})") from None
        for member in self.members:
            episode = member.counters["episodes"]
            if self.session is None:
                note(member.run_dir, f"resumed from {member.checkpoint_path} at episode {episode}")
            else:
                note(member.run_dir, f"goes on without its finished mates at episode {episode}")
            member.state = None
            if member.csv_dir.exists():
                truncate_csv_files(member.csv_dir, states[self.members.index(member)]["csv_rows"])
        self.nav_env.resume_in_flight()

    def _start_agents(self, states: list[dict[str, Any]]) -> None:
        """The members' agents as their train.start_from checkpoints left them: networks, targets, optimiser
        and epsilon (the random streams follow the collector); their replay where curriculum.carry_replay."""
        try:
            self.learner.load_members(states)
            if self.cfg.curriculum.carry_replay and all(s["buffer"] is not None for s in states):
                self.replay.load_members([s["buffer"] for s in states])
                self.replay.refuse_other_fields(self._a_transition())
            elif self.cfg.curriculum.carry_replay:
                print("train.start_from: a checkpoint holds no replay buffer; the run starts with an empty one")
        except (KeyError, RuntimeError, ValueError, TypeError, IndexError) as error:
            reason = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise CheckpointError(f"train.start_from: the checkpoints do not fit this population ({reason})") from None
        for member in self.members:
            note(member.run_dir, f"its agent starts from {member.cfg.train.start_from}")
            member.start = None

    def _a_transition(self) -> TensorDictBase:
        """What the loop stores of a step (zeros; n-step transitions carry their length): the fields a loaded
        replay must have."""
        rows = self.env.fake_tensordict().select(*factories.TRANSITION_KEYS)
        if self.n_step is not None:
            rows[STEPS_KEY] = torch.zeros_like(rows["next", "reward"])
        return rows

    def _load_states(self, states: list[dict[str, Any]]) -> None:
        self.learner.load_members(states)
        self.update_credit = states[0]["update_credit"]
        self.last_loss = torch.tensor([_logged_loss(s.get("last_loss", float("nan"))) for s in states])
        for stream, state in zip(self.agent_streams, states, strict=True):
            stream.set_state(state["generator"])
        if any(s["buffer"] is None for s in states):
            print(NO_BUFFER_NOTE)
        else:
            self.replay.load_members([s["buffer"] for s in states])
            self.replay.refuse_other_fields(self._a_transition())
        if self.learner.on_policy and self.replay.size >= self.replay.capacity:  # a full one is trained at once
            raise ValueError("the rollout is full, which a checkpoint never saves")
        if self.n_step is not None:
            self.n_step.load_members([s["n_step"] for s in states], self.device)
        self.episode_stats.load([s.get("episodes_in_flight") for s in states], self.device)
        task, blocks = self.nav_env.task, [s["task"] for s in states]
        sim = {k: torch.cat([b["sim"][k] for b in blocks], -1) for k in blocks[0]["sim"]}
        task.sim.load_state_dict(sim)
        live = [s.get("live_sim") for s in states]  # handed over in this process: the robots themselves
        if all(part is not None for part in live):
            task.sim.adopt_rows(live)
        task.goal = torch.cat([b["goal"] for b in blocks]).to(self.device)
        task.steps = torch.cat([b["steps"] for b in blocks]).to(self.device)
        task.last = type(task.last)(
            **{k: torch.cat([b["last"][k] for b in blocks]).to(self.device) for k in blocks[0]["last"]}
        )
        for generator, block in zip(task.generators, blocks, strict=True):
            generator.set_state(block["generator"])


def _logged_loss(value: object) -> float:
    """A checkpoint's last logged loss: a number (NaN before the first update), refused otherwise."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError("last_loss is not a number")
    return float(value)


def _note_interrupted(members: list[Member]) -> None:
    """Each member's note of where it stopped, which a second signal must not cut short: SIGINT and SIGTERM
    are ignored while writing, then given back (a caller in a notebook keeps its Ctrl-C, and the
    processes it starts do not inherit the ignored signals)."""
    stops = (signal.SIGINT, signal.SIGTERM)
    previous = [signal.signal(stop, signal.SIG_IGN) for stop in stops]
    try:
        for member in members:
            note_interrupted(member.run_dir, member.counters)
    finally:
        for stop, handler in zip(stops, previous, strict=True):
            signal.signal(stop, handler)


def _progress(member: Member) -> tuple[int, int, int]:
    """What members of one population share: their counters and their learner's update count (a member that
    started from another run's agent carries that run's, which a stacked optimiser's step shares)."""
    carried = member.state if member.state is not None else member.start
    return member.counters["frames"], member.counters["updates"], int(carried["updates"]) if carried else 0


def train_population(cfgs: list[DictConfig], hydra_files: list[dict[str, str]] | None = None) -> list[dict[str, Any]]:
    """Train every config to the end of its budget; their headline results, in order. ``hydra_files``:
    each job's ``.hydra/`` files (``run_folder.hydra_job_files``), saved once its folder is accepted.

    Members resumed from checkpoints written at different moments (a kill between two members'
    files) train in separate groups of equal progress: a member's numbers do not depend on its mates.
    """
    if len({population_key(cfg) for cfg in cfgs}) > 1:
        raise ConfigError("a population's jobs must differ only in seed and algo (DQN/DDQN); got several configs")
    with ExitStack() as locks:
        for cfg in cfgs:
            if cfg.run_dir:
                locks.enter_context(exclusive(Path(cfg.run_dir)))
        members = [open_member(cfg) for cfg in cfgs]
        # every member accepted (a refusal of any leaves all folders as they were); a finished one is not touched
        for member, files in zip(members, hydra_files or [{} for _ in cfgs], strict=True):
            if member.active:
                write_hydra_files(member.run_dir, files)
                if member.state is None:
                    drop_stale_logs(member)
        pending = [m for m in members if m.active]
        try:
            for progress in sorted({_progress(m) for m in pending}):
                group, session = [m for m in pending if _progress(m) == progress], None
                while group:
                    group, session = Population(group, session).run()
                    gc.collect()  # the finished population's replay (collector and policy hold it in a cycle)
        except KeyboardInterrupt:
            _note_interrupted([m for m in pending if m.active])
            raise
    return [m.result for m in members]
