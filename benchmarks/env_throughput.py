"""Environment throughput (env-steps/s, lidar noise on) versus number of environments, both backends.

Each configuration runs in a fresh child process so its peak resident memory is its own.
Random actions, automatic partial resets, second world (four cylinders plus walls).

    python benchmarks/env_throughput.py [--world second] [--sizes 1 16 256 4096] [--seconds 3]

``--against WORLD`` measures each cell in a second world too, alternating the two, and prints the
first world's rate as a fraction of the second's (a moving world against a static one: ``--world
robotis_stage4 --against second``).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import platform
import resource
import time

BACKENDS = ("pymunk", "torch", "torch+compile")
WARMUP_STEPS = 50  # resets start within the first steps; 50 cover the dynamic graphs' first compiles


def _measure(backend: str, num_envs: int, world: str, seconds: float, threads: int, queue: mp.Queue) -> None:
    """Steps/s and peak RSS of one backend ("torch", "torch+compile" or "pymunk") at one batch size."""
    import torch

    from tb3rl.envs.config import EnvConfig
    from tb3rl.envs.task import NavTask
    from tb3rl.worlds import load_world

    torch.set_num_threads(threads)
    config = EnvConfig(sim=backend.split("+")[0], sim_compile=backend.endswith("+compile"))
    task = NavTask(load_world(world), config, num_envs, seed=0)
    task.reset()
    generator = torch.Generator().manual_seed(0)

    def step() -> None:
        result = task.step(torch.randint(0, 5, (num_envs,), generator=generator))
        done = result.terminated | result.truncated
        if done.any():
            task.reset(done)

    # warm-up: compilation where asked for, including the dynamic-shape graphs of the first resets
    for _ in range(WARMUP_STEPS):
        step()
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds or steps < 3:
        step()
        steps += 1
    rate = steps * num_envs / (time.perf_counter() - start)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    queue.put((rate, peak_mb))


def measure(backend: str, num_envs: int, world: str, seconds: float, threads: int) -> tuple[float, float]:
    context = mp.get_context("spawn")
    queue = context.Queue()
    process = context.Process(target=_measure, args=(backend, num_envs, world, seconds, threads, queue))
    process.start()
    result = queue.get()
    process.join()
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", default="second")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 16, 256, 4096])
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads per process")
    parser.add_argument("--backends", nargs="+", choices=BACKENDS, default=list(BACKENDS))
    parser.add_argument("--against", help="a second world, measured side by side: the rate as a fraction of it")
    parser.add_argument("--repeats", type=int, default=1, help="alternations of the two worlds (with --against)")
    args = parser.parse_args()
    if args.against:
        compare_worlds(args)
        return
    print(f"machine: {platform.machine()}, {args.threads} torch thread(s) per process, world {args.world}, noise on")
    backends = args.backends
    ratio = "pymunk" in backends and len(backends) > 1
    header = "".join(f" {b + ' steps/s':>22s} {'peak MB':>8s}" for b in backends)
    print(f"{'envs':>6s}" + header + ("  best torch / pymunk" if ratio else ""))
    for n in args.sizes:
        rates = {}
        cells = []
        for backend in backends:
            rates[backend], peak = measure(backend, n, args.world, args.seconds, args.threads)
            cells.append(f" {rates[backend]:22.0f} {peak:8.0f}")
        best = max(rate for backend, rate in rates.items() if backend != "pymunk") / rates["pymunk"] if ratio else None
        print(f"{n:6d}" + "".join(cells) + (f"  {best:18.1f}x" if best is not None else ""))


def compare_worlds(args: argparse.Namespace) -> None:
    """Each backend and size in ``--world`` and ``--against``, alternated ``--repeats`` times."""
    print(f"machine: {platform.machine()}, {args.threads} torch thread(s) per process, noise on")
    print(f"{'backend':>14s} {'envs':>6s} {args.world + ' steps/s':>26s} {args.against + ' steps/s':>26s}  fraction")
    for backend in args.backends:
        for n in args.sizes:
            for _ in range(args.repeats):
                first, _ = measure(backend, n, args.world, args.seconds, args.threads)
                second, _ = measure(backend, n, args.against, args.seconds, args.threads)
                print(f"{backend:>14s} {n:6d} {first:26.0f} {second:26.0f}  {first / second:8.2f}")


if __name__ == "__main__":
    main()
