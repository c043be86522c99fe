"""Time to solve: wall-clock until the paper's test protocol first reaches 95 % success on the
first world with DDQN (evaluated every --eval-every episodes), median over seeds.

    python benchmarks/time_to_solve.py [--seeds 1 2 3] [--eval-every 20] [--max-episodes 600] [--together]
                                       [overrides ...]

Each seed is a run of its own (a population of one); ``--together`` trains the seeds as one
population, each timed until its own solve. Extra arguments are Hydra overrides (e.g.
train.num_envs=8 train.learner=torchrl).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from omegaconf import DictConfig

from tb3rl.config import compose_config
from tb3rl.population import train_population
from tb3rl.training.job import train_job


def _config(args: argparse.Namespace, seed: int, run_dir: str) -> DictConfig:
    return compose_config(
        [
            "algo=ddqn",
            "world=first",
            f"seed={seed}",
            f"train.episodes={args.max_episodes}",
            f"train.eval_every_episodes={args.eval_every}",
            f"train.stop_at_success_rate={args.target}",
            "train.progress=false",
            "train.checkpoint_every_episodes=0",
            f"run_dir={run_dir}",
            *args.overrides,
        ]
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--eval-every", type=int, default=20)
    parser.add_argument("--max-episodes", type=int, default=600)
    parser.add_argument("--target", type=float, default=0.95)
    parser.add_argument("--together", action="store_true", help="all seeds in one population")
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as root:
        cfgs = [_config(args, seed, f"{root}/{seed}") for seed in args.seeds]
        start = time.perf_counter()
        if args.together:
            train_population(cfgs)
        times = []
        for cfg in cfgs:
            if not args.together:
                start = time.perf_counter()
                train_job(cfg)
            total = time.perf_counter() - start
            timing = json.loads((Path(cfg.run_dir) / "timing.json").read_text())
            hits = [e for e in timing["periodic_eval"] if e["success_rate"] >= args.target]
            solved = hits[0]["seconds"] if hits else float("nan")
            episode = hits[0]["episode"] if hits else None
            times.append(solved)
            print(f"seed {cfg.seed}: solved at episode {episode} after {solved:.0f} s (process total {total:.0f} s)")
    finite = [t for t in times if t == t]
    median = statistics.median(finite) if len(finite) == len(times) else float("nan")
    print(
        f"median time to {100 * args.target:.0f} % success over {len(times)} seeds: {median:.0f} s "
        f"(overrides: {' '.join(args.overrides) or 'none'})"
    )


if __name__ == "__main__":
    main()
