"""Environment throughput (env-steps/s, lidar noise on) versus number of environments, both backends.

Each configuration runs in a fresh child process so its peak resident memory is its own.
Random actions, automatic partial resets, second world (four cylinders plus walls).

    python benchmarks/env_throughput.py [--world second] [--sizes 1 16 256 4096] [--seconds 3]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import platform
import resource
import time


def _measure(backend: str, num_envs: int, world: str, seconds: float, queue: mp.Queue) -> None:
    import torch

    from tb3rl.envs.config import EnvConfig
    from tb3rl.envs.task import NavTask
    from tb3rl.worlds import load_world

    torch.set_num_threads(1)
    task = NavTask(load_world(world), EnvConfig(sim=backend), num_envs, seed=0)
    task.reset()
    generator = torch.Generator().manual_seed(0)

    def step() -> None:
        result = task.step(torch.randint(0, 5, (num_envs,), generator=generator))
        done = result.terminated | result.truncated
        if done.any():
            task.reset(done)

    step()
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds or steps < 3:
        step()
        steps += 1
    rate = steps * num_envs / (time.perf_counter() - start)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    queue.put((rate, peak_mb))


def measure(backend: str, num_envs: int, world: str, seconds: float) -> tuple[float, float]:
    context = mp.get_context("spawn")
    queue = context.Queue()
    process = context.Process(target=_measure, args=(backend, num_envs, world, seconds, queue))
    process.start()
    result = queue.get()
    process.join()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", default="second")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 256, 4096])
    parser.add_argument("--seconds", type=float, default=3.0)
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, one torch thread per process, world {args.world}, noise on")
    columns = ("envs", "torch steps/s", "peak MB", "pymunk steps/s", "peak MB", "torch/pymunk")
    widths = (6, 14, 8, 15, 8, 13)
    print(" ".join(f"{c:>{w}s}" for c, w in zip(columns, widths, strict=True)))
    for n in args.sizes:
        torch_rate, torch_mb = measure("torch", n, args.world, args.seconds)
        pymunk_rate, pymunk_mb = measure("pymunk", n, args.world, args.seconds)
        ratio = torch_rate / pymunk_rate
        print(f"{n:6d} {torch_rate:14.0f} {torch_mb:8.0f} {pymunk_rate:15.0f} {pymunk_mb:8.0f} {ratio:12.1f}x")


if __name__ == "__main__":
    main()
