"""Where one batched environment step goes: CPU ms per step of each part, torch backend.

The loop of ``env_throughput.py`` (random actions, automatic partial resets, lidar noise on),
with the simulator step, the full-batch observation, the partial resets and, inside those, goal
sampling and the reset robots' observation timed by ``time.process_time`` (CPU time of the
process, robust to other jobs on the cores).

    python benchmarks/env_step_parts.py [--envs 4096] [--world second] [--steps 300] [--eager]
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from collections.abc import Callable

import torch

from tb3rl.envs.config import EnvConfig
from tb3rl.envs.task import NavTask
from tb3rl.worlds import load_world

WARMUP_STEPS = 60  # past the first resets' dynamic-shape compiles


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", type=int, default=4096)
    parser.add_argument("--world", default="second")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--eager", action="store_true", help="the eager torch backend instead of the compiled one")
    args = parser.parse_args()
    torch.set_num_threads(1)
    n = args.envs
    task = NavTask(load_world(args.world), EnvConfig(sim="torch", sim_compile=not args.eager), n, seed=0)
    seconds: dict[str, float] = defaultdict(float)

    def timed(name: str, function: Callable) -> Callable:
        def run(*arguments: object) -> object:
            start = time.process_time()
            result = function(*arguments)
            seconds[name] += time.process_time() - start
            return result

        return run

    # instance attributes shadow the methods: only this task's calls are timed
    task.sim.step = timed("simulator step", task.sim.step)
    task._observe_all = timed("observation, all robots", task._observe_all)
    task.sample_goals = timed("  goal sampling", task.sample_goals)
    task._observe_some = timed("  observation of those reset", task._observe_some)
    reset = timed("partial resets", task.reset)
    generator = torch.Generator().manual_seed(0)
    resets = 0

    def step() -> None:
        nonlocal resets
        result = task.step(torch.randint(0, 5, (n,), generator=generator))
        done = result.terminated | result.truncated
        if done.any():
            resets += int(done.sum())
            reset(done)

    task.reset()
    for _ in range(WARMUP_STEPS):
        step()
    seconds.clear()
    resets = 0
    start = time.process_time()
    for _ in range(args.steps):
        step()
    total = time.process_time() - start
    backend = "eager" if args.eager else "compiled"
    print(f"{n} envs, {args.world} world, {backend} torch backend, 1 thread, {args.steps} steps")
    print(f"{'whole step':32s} {total / args.steps * 1e3:7.3f} ms  ({args.steps * n / total:,.0f} env-steps/s)")
    for name in ("simulator step", "observation, all robots", "partial resets"):
        print(f"{name:32s} {seconds[name] / args.steps * 1e3:7.3f} ms")
        if name == "partial resets":
            print(f"{'  robots reset per step':32s} {resets / args.steps:7.1f}")
            for part in ("  goal sampling", "  observation of those reset"):
                print(f"{part:32s} {seconds[part] / args.steps * 1e3:7.3f} ms")


if __name__ == "__main__":
    main()
