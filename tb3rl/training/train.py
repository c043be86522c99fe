"""``train(cfg) -> metrics``: train a DQN-family agent, evaluate it by the paper's protocol.

The loop reads as a story: seed, environments, networks, loss, buffer, collector, (resume),
collect-and-learn, checkpoint, evaluate, save. ``launch/run.py`` is only a Hydra wrapper.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.modules import reset_noise
from tqdm import tqdm

from tb3rl.envs.config import EnvConfig, env_config_from
from tb3rl.envs.nav_env import NavEnv
from tb3rl.seeding import REPLAY_STREAM, derived_seed
from tb3rl.training import factories
from tb3rl.training.checkpoint import (
    FORMAT,
    CheckpointError,
    csv_row_counts,
    load_sampler_trees,
    sampler_trees,
    save_checkpoint,
    truncate_csv_files,
)
from tb3rl.training.episode_stats import EpisodeStatsAcrossResume
from tb3rl.training.evaluate import run_test_protocol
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
    refuse_stray_results,
    resolve_run_dir,
    scaled_budget,
    write_run_folder,
)
from tb3rl.training.loggers import RunLogger
from tb3rl.training.nstep import NStepWindow
from tb3rl.training.periodic import Every, run_due
from tb3rl.training.run_folder import (
    exclusive,
    note_interrupted,
    read_results,
    write_hydra_files,
)
from tb3rl.worlds import World, world_from_config

# what _Run.state_dict writes and load_state_dict reads
RESUME_KEYS = (
    "config",
    "actor",
    "loss",
    "optimizer",
    "target_updater",
    "exploration",
    "buffer",
    "buffer_writer",
    "counters",
    "update_credit",
    "recent_success",
    "periodic_eval",
    "rng",
    "csv_rows",
)


class _Run:
    """The mutable state of one training run: everything a checkpoint must carry."""

    def __init__(self, cfg: DictConfig, run_dir: Path, world: World, env_config: EnvConfig) -> None:
        self.cfg = cfg
        self.run_dir = run_dir
        self.world = world
        self.env_config = env_config
        self.device = factories.resolve_device(cfg.device)
        # ---- seed, environments, networks
        if cfg.train.torch_threads:
            torch.set_num_threads(cfg.train.torch_threads)
        torch.manual_seed(cfg.seed)
        num_envs = cfg.train.num_envs
        self.nav_env = NavEnv(
            world,
            env_config,
            num_envs=num_envs,
            device=self.device,
            seed=cfg.seed,
            trace_keys=False,
            check_actions=False,
        )
        self.env = factories.with_episode_stats(self.nav_env)
        self.actor = factories.make_actor(cfg.network, self.env, self.device, cfg.algo)
        self.exploration = factories.make_exploration(cfg.exploration, self.env, self.device)
        self.policy = TensorDictSequential(self.actor, self.exploration)
        # ---- loss, target network, optimiser, replay buffer
        self.loss = factories.make_loss(cfg.algo, self.actor)
        self.loss_fn = torch.compile(self.loss) if cfg.train.compile else self.loss
        self.target_updater = factories.make_target_updater(cfg.algo, self.loss)
        self.optimizer = factories.make_optimizer(cfg.optim, self.loss)
        replay_seed = derived_seed(cfg.seed, REPLAY_STREAM)
        self.buffer = factories.make_replay_buffer(cfg.replay_buffer, self.device, replay_seed)
        n_step = cfg.algo.n_step
        self.n_step = NStepWindow(n_step, cfg.algo.gamma, factories.TRANSITION_KEYS) if n_step > 1 else None
        self.episode_stats = EpisodeStatsAcrossResume()
        self.logger = RunLogger(run_dir, cfg.logger)
        self.csv_dir = run_dir / "csv" / "scalars"
        self.counters = {"frames": 0, "episodes": 0, "updates": 0}
        self.update_credit = 0.0
        self.recent_success: deque[float] = deque(maxlen=100)
        self.periodic_eval: list[dict[str, Any]] = []
        self.last_loss = float("nan")
        self.eval_seconds: list[dict[str, float]] = []  # wall-clock of periodic evals, kept out of results.json
        self.started = time.perf_counter()
        self.window = (self.started, 0, 0)  # (time, frames, updates) at the last log
        self.progress: tqdm | None = None

    # ------------------------------------------------------------------ checkpoints

    def state_dict(self) -> dict[str, Any]:
        filled, keep = len(self.buffer), self.cfg.train.checkpoint_buffer
        return {
            "config": OmegaConf.to_container(self.cfg, resolve=True),
            "actor": self.actor.state_dict(),
            "loss": self.loss.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "target_updater": getattr(self.target_updater, "counter", None),
            "exploration": self.exploration.state_dict(),
            # only the filled part of the (lazily allocated, possibly 1M-row) storage
            # as a plain dict of tensors: checkpoints load with weights_only=True, which refuses TensorDicts
            "buffer": self.buffer.storage.get(torch.arange(filled)).cpu().to_dict() if filled and keep else None,
            "buffer_writer": self.buffer.writer.state_dict() if keep else None,
            "counters": dict(self.counters),
            "update_credit": self.update_credit,
            "recent_success": list(self.recent_success),
            "periodic_eval": self.periodic_eval,
            "rng": {"torch": torch.get_rng_state(), "task": self.nav_env.task.state_dict()},
            "priorities": self._priorities(filled) if self.cfg.replay_buffer.prioritized and keep else None,
            "n_step": self.n_step.state_dict() if self.n_step is not None else None,
            "episodes_in_flight": self.episode_stats.in_flight(slice(None)),
            "csv_rows": csv_row_counts(self.csv_dir) if self.csv_dir.exists() else {},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.loss.load_state_dict(state["loss"])
        self.optimizer.load_state_dict(state["optimizer"])
        if state["target_updater"] is not None:
            self.target_updater.counter = state["target_updater"]
        self.exploration.load_state_dict(state["exploration"])
        if state["buffer"] is not None:
            rows = TensorDict(state["buffer"], batch_size=[len(state["buffer"]["action"])])
            self.buffer.extend(rows.to(self.device))
        if state["buffer_writer"] is not None:
            self.buffer.writer.load_state_dict(state["buffer_writer"])
        else:
            print(NO_BUFFER_NOTE)
        self.counters = dict(state["counters"])
        self.update_credit = state["update_credit"]
        self.recent_success.extend(state["recent_success"])
        self.periodic_eval = list(state["periodic_eval"])
        if state.get("priorities") is not None:
            self._load_priorities(state["priorities"])
        if self.n_step is not None and state.get("n_step") is not None:
            self.n_step.load_state_dict(state["n_step"], self.device)
        self.episode_stats.load([state.get("episodes_in_flight")], self.device)
        self.nav_env.restore_episodes(state["rng"]["task"])
        if self.csv_dir.exists():
            truncate_csv_files(self.csv_dir, state["csv_rows"])

    def _priorities(self, filled: int) -> dict[str, Any]:
        """The prioritised sampler's state: its generator and its trees (tb3rl.training.checkpoint)."""
        sampler = self.buffer.sampler
        return {"generator": sampler._rng.get_state(), **sampler_trees(sampler, filled)}

    def _load_priorities(self, state: dict[str, Any]) -> None:
        self.buffer.sampler._rng.set_state(state["generator"])
        load_sampler_trees(self.buffer.sampler, state)

    def resume(self, state: dict[str, Any], path: Path) -> None:
        try:
            self.load_state_dict(state)
        except (KeyError, RuntimeError, ValueError, TypeError, IndexError) as error:
            reason = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise CheckpointError(f"checkpoint '{path}' does not fit this run ({reason})") from None
        self.logger.note(f"resumed from {path} at episode {self.counters['episodes']}")

    # ------------------------------------------------------------------ collecting and learning

    def budget_left(self) -> bool:
        episodes, frames = scaled_budget(self.cfg)
        if episodes is not None and self.counters["episodes"] >= episodes:
            return False
        return not (frames is not None and self.counters["frames"] >= frames)

    def record_episodes(self, data: TensorDictBase) -> int:
        steps = data.reshape(self.cfg.train.num_envs, -1)["next"]  # [envs, time]
        after = self.episode_stats.complete_steps(steps).reshape(data.shape)
        ended = after["done"].squeeze(-1)
        if not ended.any():
            return 0
        log_episodes(after[ended], self.counters, self.recent_success, self.logger)
        return int(ended.sum())

    def learn(self, new_frames: int) -> None:
        if len(self.buffer) < self.cfg.train.learning_starts:
            return
        self.update_credit += new_frames * self.cfg.train.updates_per_frame
        count = int(self.update_credit)
        self.update_credit -= count
        max_norm = self.cfg.optim.max_grad_norm
        for sample in self._samples(count):
            losses = self.loss_fn(sample)
            self.optimizer.zero_grad(set_to_none=True)
            losses["loss"].backward()
            if max_norm is not None:
                torch.nn.utils.clip_grad_norm_(self.loss.parameters(), max_norm)
            self.optimizer.step()
            self.target_updater.step()
            if self.cfg.replay_buffer.prioritized:
                self.buffer.update_tensordict_priority(sample)
            if self.cfg.network.noisy:  # new noise after every update (Fortunato et al. 2018)
                self.actor.apply(reset_noise)
            self.last_loss = losses["loss"].detach()
        self.counters["updates"] += count
        self.exploration.step(count)

    def _samples(self, count: int) -> Iterator[TensorDictBase]:
        """``count`` uniform batches for the updates after one collector batch.

        The buffer does not change between those updates, so one draw of ``count`` x batch rows
        split in ``count`` is the same distribution as ``count`` draws, at one call's overhead
        (~0.4 ms an update on 2 CPU cores, a seventh of a 16-env update). Prioritised sampling
        reads the priorities the previous update wrote, so it draws one batch at a time.
        """
        size = self.cfg.replay_buffer.batch_size
        if count <= 1 or self.cfg.replay_buffer.prioritized:
            for _ in range(count):
                yield self.buffer.sample(size)
            return
        yield from self.buffer.sample(count * size).reshape(count, size).unbind(0)

    def evaluate(self, seed_offset: int = 1) -> tuple[dict[str, Any], list]:
        ev = self.cfg.eval
        return run_test_protocol(
            self.actor,
            self.world,
            self.env_config,
            trials_per_goal=ev.trials_per_goal,
            epsilon=ev.epsilon,
            seed=self.cfg.seed + seed_offset,
            device=self.device,
        )

    # ------------------------------------------------------------------ periodic work

    def log(self) -> None:
        """Rates over the frames since the last log, epsilon and the last loss."""
        frames, updates, now = self.counters["frames"], self.counters["updates"], time.perf_counter()
        elapsed = max(now - self.window[0], 1e-9)
        rate, update_rate = (frames - self.window[1]) / elapsed, (updates - self.window[2]) / elapsed
        self.window = (now, frames, updates)
        epsilon = float(self.exploration.eps)
        self.logger.log_scalar("train/epsilon", epsilon, step=frames)
        self.logger.log_scalar("train/steps_per_second", rate, step=frames)
        self.logger.log_scalar("train/updates_per_second", update_rate, step=frames)
        self.logger.log_scalar("loss/td", float(self.last_loss), step=frames)
        success = sum(self.recent_success) / max(len(self.recent_success), 1)
        self.progress.set_postfix(
            frames=frames, success=f"{success:.2f}", eps=f"{epsilon:.3f}", sps=f"{rate:.0f}", refresh=False
        )

    def evaluate_along(self) -> bool:
        """The test protocol during training (its own seed offset: training is unchanged); True once it
        reaches ``train.stop_at_success_rate``."""
        episodes = self.counters["episodes"]
        summary, _ = self.evaluate(seed_offset=episodes)
        log_eval(self.logger, summary, episodes)
        self.periodic_eval.append({"episode": episodes, **headline(summary)})
        seconds = time.perf_counter() - self.started
        self.eval_seconds.append({"episode": episodes, "seconds": seconds, "success_rate": summary["success_rate"]})
        target = self.cfg.train.stop_at_success_rate
        return target is not None and summary["success_rate"] >= target

    def checkpoint(self) -> None:
        save_checkpoint(self.run_dir / CHECKPOINT_NAME, self.state_dict())

    # ------------------------------------------------------------------ the loop

    def collect_and_learn(self, collector: Any) -> None:
        """Collect, store, learn and do the periodic work until the budget (or the target) is reached."""
        train_cfg = self.cfg.train
        schedule = [
            Every("frames", train_cfg.log_every_frames, self.log),
            Every("episodes", train_cfg.eval_every_episodes, self.evaluate_along),
            Every("episodes", train_cfg.checkpoint_every_episodes, self.checkpoint),
        ]
        for row in schedule:
            row.start(self.counters)
        by_episode = scaled_budget(self.cfg)[0] is not None
        self.started = time.perf_counter()
        self.window = (self.started, self.counters["frames"], self.counters["updates"])
        batches = iter(collector)
        while self.budget_left():
            data = next(batches)
            episodes_ended = self.record_episodes(data)
            if episodes_ended and self.cfg.algo.target_update.copy_on_episode_end:
                factories.copy_target(self.loss)
            self.store(data)
            self.counters["frames"] += data.numel()
            self.learn(data.numel())
            self.progress.update(episodes_ended if by_episode else data.numel())
            if run_due(schedule, self.counters):
                break

    def store(self, data: TensorDictBase) -> None:
        """The collected steps into the replay buffer: as they are, or as n-step transitions."""
        if self.n_step is None:
            self.buffer.extend(data.reshape(-1).select(*factories.TRANSITION_KEYS))
            return
        steps = data.reshape(self.cfg.train.num_envs, -1)  # [envs, time]
        for t in range(steps.shape[1]):
            transitions = self.n_step.push(steps[:, t])
            if len(transitions):
                self.buffer.extend(transitions)

    def progress_bar(self) -> tqdm:
        episodes, frames = scaled_budget(self.cfg)
        by_episode = episodes is not None
        return tqdm(
            total=episodes if by_episode else frames,
            initial=self.counters["episodes"] if by_episode else self.counters["frames"],
            unit="ep" if by_episode else "frame",
            disable=not self.cfg.train.progress,
            dynamic_ncols=True,
        )


def train(cfg: DictConfig, hydra_files: dict[str, str] | None = None) -> dict[str, Any]:
    """Train, evaluate by the paper's protocol, write the run folder; returns the eval summary.
    ``hydra_files`` (``run_folder.hydra_job_files``) are saved once the folder is accepted."""
    check_budget(cfg)
    run_dir = resolve_run_dir(cfg)
    world = world_from_config(cfg.world)
    env_config = env_config_from(cfg)
    with exclusive(run_dir):
        return _train_in(cfg, run_dir, world, env_config, hydra_files or {})


def _train_in(
    cfg: DictConfig, run_dir: Path, world: World, env_config: EnvConfig, hydra_files: dict[str, str]
) -> dict[str, Any]:
    """The story: resume or start, collect and learn, checkpoint, evaluate, write the run folder."""
    checkpoint_path = run_dir / CHECKPOINT_NAME
    refuse_stray_results(run_dir, checkpoint_path)
    state = checkpoint_to_resume(cfg, run_dir, checkpoint_path, RESUME_KEYS, (FORMAT,))
    finished = read_results(run_dir) if state is not None else None
    if finished is not None:
        print(f"{run_dir} already finished; not training again (delete results.json to re-evaluate)")
        return {"run_dir": str(run_dir), **headline(finished["eval"])}
    write_hydra_files(run_dir, hydra_files)  # accepted: from here on the folder is this job's
    run = _Run(cfg, run_dir, world, env_config)
    if state is not None:
        run.resume(state, checkpoint_path)
    frames_per_batch = cfg.train.frames_per_batch or cfg.train.num_envs
    collector = factories.make_collector(run.env, run.policy, frames_per_batch, run.device)
    if state is not None:  # after the collector, whose set-up may draw from the global stream
        torch.set_rng_state(state["rng"]["torch"])
    frames_at_start = run.counters["frames"]
    run.logger.note(
        f"{cfg.algo.name} on {world.name}, seed {cfg.seed}: {budget_text(cfg)} from episode "
        f"{run.counters['episodes']}, single trainer"
    )
    run.progress = run.progress_bar()
    try:
        run.collect_and_learn(collector)
    except KeyboardInterrupt:
        note_interrupted(run_dir, run.counters)
        raise
    finally:
        run.progress.close()
        collector.shutdown()
    train_seconds = time.perf_counter() - run.started
    run.checkpoint()

    summary, trajectories = run.evaluate()
    if not run.periodic_eval or run.periodic_eval[-1]["episode"] != run.counters["episodes"]:
        log_eval(run.logger, summary, run.counters["episodes"])  # one eval row per episode step
    timing = {
        "train_seconds_this_session": train_seconds,
        "frames_this_session": run.counters["frames"] - frames_at_start,
        "device": str(run.device),
        "periodic_eval": run.eval_seconds,
    }
    done = FinishedRun(cfg, world, run.counters, list(run.recent_success), run.periodic_eval, timing)
    return write_run_folder(run_dir, done, summary, trajectories)
