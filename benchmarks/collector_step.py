"""One step of tb3rl's one-environment TorchRL collector, three ways: CPU time per step.

The paper's configuration collects one transition per update, so the collector's per-step
TensorDict bookkeeping is half of a training step. Variants, each a fresh first-world pipeline
(the Q-network's greedy actor and torchrl's epsilon-greedy module, no updates):

- ``torchrl defaults``: every environment key (poses, goals, times, collision flags too) and the
  collector's trajectory ids, which uniform replay never reads;
- ``trainer``: the environment and collector the trainer builds (``NavEnv(trace_keys=False)``,
  ``factories.make_collector``: ``track_traj_ids=False``) - the same transitions, fewer leaves to copy;
- ``trainer, env.sim_compile=true``: the same with the compiled torch backend (about 30 s of
  compiling first; numbers within 1e-4 of eager, not bit-identical, so not the default).

Prints milliseconds of the process's CPU time (``time.process_time``, robust to other jobs on the
cores) per step, variants timed round-robin.

    python benchmarks/collector_step.py [--steps 250] [--repeats 8]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Iterator

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.modules import EGreedyModule

from tb3rl.config import compose_config
from tb3rl.envs.config import env_config_from
from tb3rl.envs.nav_env import NavEnv
from tb3rl.training import factories
from tb3rl.worlds import world_from_config

VARIANTS = ("torchrl defaults", "trainer", "trainer, env.sim_compile=true")


def make_steps(variant: str) -> Iterator[TensorDictBase]:
    """An endless one-env collector for ``variant``, warmed up (compiled graphs built)."""
    overrides = ["world=first"] + (["env.sim_compile=true"] if variant == VARIANTS[2] else [])
    cfg = compose_config(overrides)
    torch.manual_seed(1)
    cpu = torch.device("cpu")
    lean = variant != VARIANTS[0]
    nav_env = NavEnv(world_from_config(cfg.world), env_config_from(cfg), num_envs=1, seed=1, trace_keys=not lean)
    env = factories.with_episode_stats(nav_env)
    policy = TensorDictSequential(
        factories.make_actor(cfg.network, env, cpu), EGreedyModule(env.action_spec_unbatched, eps_init=0.5, eps_end=0.5)
    )
    if lean:
        collector = factories.make_collector(env, policy, 1, cpu)
    else:
        collector = Collector(
            env, policy, frames_per_batch=1, total_frames=-1, device=cpu, use_buffers=True, return_same_td=True
        )
    steps = iter(collector)
    for _ in range(3000):  # through several resets, so every compiled shape is built
        next(steps)
    return steps


def time_steps(steps: Iterator[TensorDictBase], count: int) -> float:
    start = time.process_time()
    for _ in range(count):
        next(steps)
    return (time.process_time() - start) / count * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=250)
    parser.add_argument("--repeats", type=int, default=8)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, 1 thread; CPU ms per collector step, {args.repeats} x {args.steps} steps")
    collectors = {variant: make_steps(variant) for variant in VARIANTS}
    timings: dict[str, list[float]] = {variant: [] for variant in VARIANTS}
    for _ in range(args.repeats):
        for variant, steps in collectors.items():
            timings[variant].append(time_steps(steps, args.steps))
    baseline = statistics.median(timings[VARIANTS[0]])
    print(f"{'variant':32s} {'median':>7s} {'min':>7s}  vs defaults")
    for variant, values in timings.items():
        median = statistics.median(values)
        print(f"{variant:32s} {median:7.3f} {min(values):7.3f}  {median / baseline:.2f}x")


if __name__ == "__main__":
    main()
