"""Population training throughput: agent-steps/s for P members in one process against SB3's DQN.

Each measurement runs in its own process (one thread, as the trainer's default), so its peak memory
is its own: Stable-Baselines3 DQN on ``tb3rl/TurtleBot3Nav-v0`` (first world, the authors' settings:
batch 64, one update per step, 1M buffer, 256x256 MLP) and tb3rl populations of P DQN members with
the authors' network (dropout 0.2 before the output layer, which SB3 cannot express; ``--no-dropout``
removes it). A member's rate is its frames over the steady log windows after ``--warmup`` frames.

    python benchmarks/population.py [--sizes 1 5 10 30] [--frames 3000] [--warmup 1000]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def measure_sb3(frames: int, warmup: int) -> dict[str, float]:
    from train_throughput import sb3_steps_per_second  # beside this script (its folder is on sys.path)

    return {"agent_steps_per_second": sb3_steps_per_second(frames, warmup)[0]}


def measure_population(
    members: int, frames: int, warmup: int, dropout: bool, overrides: tuple[str, ...] = ()
) -> dict[str, float]:
    from tb3rl.config import compose_config
    from tb3rl.population import train_population
    from tb3rl.training.plots import read_scalar_csv

    with tempfile.TemporaryDirectory() as root:
        cfgs = [
            compose_config(
                [
                    "algo=dqn",
                    *([] if dropout else ["network.dropout=0"]),
                    *overrides,
                    "train.episodes=null",
                    f"train.frames={frames + warmup}",
                    "train.progress=false",
                    f"train.log_every_frames={max(frames // 6, 100)}",
                    "train.checkpoint_every_episodes=0",
                    "eval.trials_per_goal=1",
                    f"seed={seed}",
                    f"run_dir={root}/{seed}",
                ]
            )
            for seed in range(members)
        ]
        train_population(cfgs)
        steps, rates = read_scalar_csv(Path(root) / "0" / "csv/scalars/train/steps_per_second.csv")
    steady = (steps > warmup + 1) & (rates > 0)
    return {"agent_steps_per_second": members * float(np.mean(rates[steady]))}


def run_one(
    kind: str, members: int, frames: int, warmup: int, dropout: bool, precision: str, overrides: tuple[str, ...] = ()
) -> dict[str, float]:
    """One measurement in a fresh process; adds its peak resident memory."""
    import torch

    torch.set_num_threads(1)
    torch.set_float32_matmul_precision(precision)
    if kind == "sb3":
        result = measure_sb3(frames, warmup)
    else:
        result = measure_population(members, frames, warmup, dropout, overrides)
    result["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 5, 10, 30])
    parser.add_argument("--frames", type=int, default=3000, help="frames per member, measured after the warm-up")
    parser.add_argument("--warmup", type=int, default=1000)
    parser.add_argument("--no-dropout", action="store_true")
    parser.add_argument(
        "--matmul-precision",
        default="highest",
        choices=["highest", "high", "medium"],
        help="torch.set_float32_matmul_precision for every measurement (benchmarks/matmul_precision.py)",
    )
    parser.add_argument(
        "--override", action="append", default=[], help="a config override for every population (repeatable)"
    )
    parser.add_argument("--one", nargs=2, metavar=("KIND", "P"), help=argparse.SUPPRESS)  # a child process
    args = parser.parse_args()
    if args.one:
        kind, members = args.one[0], int(args.one[1])
        dropout, overrides = not args.no_dropout, tuple(args.override)
        one = run_one(kind, members, args.frames, args.warmup, dropout, args.matmul_precision, overrides)
        print(json.dumps(one))
        return
    rows = []
    for kind, members in [("sb3", 1)] + [("population", p) for p in args.sizes]:
        command = [sys.executable, __file__, "--one", kind, str(members), f"--frames={args.frames}"]
        command += [f"--warmup={args.warmup}", f"--matmul-precision={args.matmul_precision}"]
        command += ["--no-dropout"] if args.no_dropout else []
        command += [f"--override={override}" for override in args.override]
        output = subprocess.run(command, capture_output=True, text=True, check=True).stdout
        rows.append((kind, members, json.loads(output.strip().splitlines()[-1])))
    sb3 = rows[0][2]["agent_steps_per_second"]
    print(f"{'trainer':<22}{'agent-steps/s':>15}{'x SB3':>8}{'peak MiB':>10}")
    for kind, members, result in rows:
        name = "Stable-Baselines3 DQN" if kind == "sb3" else f"tb3rl population P={members}"
        rate = result["agent_steps_per_second"]
        print(f"{name:<22}{rate:>15.0f}{rate / sb3:>8.2f}{result['peak_rss_mib']:>10.0f}")


if __name__ == "__main__":
    main()
