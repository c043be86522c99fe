"""Population training throughput: agent-steps/s for P members in one process against SB3's DQN.

Each measurement runs in its own process (one thread, as the trainer's default), so its peak memory
is its own: Stable-Baselines3 DQN on ``tb3rl/TurtleBot3Nav-v0`` (first world, the authors' settings:
batch 64, one update per step, 1M buffer, 256x256 MLP) and tb3rl populations of P DQN members with
the authors' network (dropout 0.2 before the output layer, which SB3 cannot express; ``--no-dropout``
removes it). A member's rate is its frames over the steady log windows after ``--warmup`` frames.

``--updates-only P`` adds a row of the same population's learning alone: ``Population.learn()``
(replay sampling, dropout masks, the stacked update, epsilon) called ``--frames`` times on the
replay that ``--warmup`` collected steps filled, with no environment, collector or logging - an
upper bound on any population step at UTD 1 with this arithmetic.

Each tb3rl row also prints the arithmetic limit (benchmarks/step_arithmetic.py), measured in its own
process after its run: the agent-steps/s the device's best rate on the update's largest stacked
product allows for the configured update's FLOPs, and the row's fraction of it. ``--breakdown P``
prints where one step of a P-member population goes (products, dropout masks, replay sampling,
Adam, clipping, the loss and other elementwise work, record and store, the collector and
environment, logging).

``--protocol-agent-steps`` (the paper protocol's 8.40 M, docs/results/paper_more_seeds) turns each
population row into the wall-clock of that protocol on ``--cores`` processes, at the row's rate and at
its limit: the figure the limit predicts on a CPU other than the one where the protocol ran.

``--numerics portable fast`` measures every row under each of tb3rl.numerics' modes, side by side (each
child process pins its mode before torch loads, as the programs do; default: the programs' default).

    python benchmarks/population.py [--sizes 1 5 10 30] [--frames 3000] [--warmup 1000] [--updates-only 10]
                                    [--breakdown 10] [--override algo=ddqn]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def measure_sb3(frames: int, warmup: int) -> dict[str, float]:
    from train_throughput import sb3_steps_per_second  # beside this script (its folder is on sys.path)

    return {"agent_steps_per_second": sb3_steps_per_second(frames, warmup)}


def member_configs(
    root: str, members: int, frames: int, log_every: int, dropout: bool, overrides: tuple[str, ...]
) -> list:
    """Seeds 0..P-1 of DQN with the authors' settings, budgeted in frames."""
    from tb3rl.config import compose_config

    return [
        compose_config(
            [
                "algo=dqn",
                *([] if dropout else ["network.dropout=0"]),
                *overrides,
                "train.episodes=null",
                f"train.frames={frames}",
                "train.progress=false",
                f"train.log_every_frames={log_every}",
                "train.checkpoint_every_episodes=0",
                "eval.trials_per_goal=1",
                f"seed={seed}",
                f"run_dir={root}/{seed}",
            ]
        )
        for seed in range(members)
    ]


def measure_population(
    members: int, frames: int, warmup: int, dropout: bool, overrides: tuple[str, ...] = ()
) -> dict[str, float]:
    from tb3rl.population import train_population
    from tb3rl.training.plots import read_scalar_csv

    with tempfile.TemporaryDirectory() as root:
        cfgs = member_configs(root, members, frames + warmup, max(frames // 6, 100), dropout, overrides)
        train_population(cfgs)
        steps, rates = read_scalar_csv(Path(root) / "0" / "csv/scalars/train/steps_per_second.csv")
    steady = (steps > warmup + 1) & (rates > 0)
    return {"agent_steps_per_second": members * float(np.mean(rates[steady])), **_limit(cfgs[0], members)}


def _limit(cfg: object, members: int) -> dict[str, float]:
    """The arithmetic limit in agent-steps/s at one update an agent-step, measured in this process."""
    from step_arithmetic import product_rate, update_flops  # beside this script; torch after the numerics pin

    batch = cfg.replay_buffer.batch_size
    rate = product_rate(cfg, members, batch)
    return {"product_gflops": rate / 1e9, "limit_agent_steps_per_second": rate / update_flops(cfg, batch)}


def _filled_population(
    root: str, members: int, warmup: int, frames: int, dropout: bool, overrides: tuple[str, ...]
) -> object:
    """A population of members budgeted ``frames`` (logging every sixth), its replay filled by ``warmup`` steps."""
    from tb3rl.population.trainer import Population, open_member

    cfgs = member_configs(root, members, frames, max(frames // 6, 100), dropout, overrides)
    population = Population([open_member(cfg) for cfg in cfgs])
    batches = iter(population.collector)
    for _ in range(warmup):
        population.store(next(batches).reshape(population.size, population.num_envs))
    if population.replay.size < population.train_cfg.learning_starts:
        raise SystemExit(f"--warmup {warmup}: fewer replay rows than train.learning_starts, so no update runs")
    return population


def measure_breakdown(
    members: int, frames: int, warmup: int, dropout: bool, overrides: tuple[str, ...] = ()
) -> dict[str, float]:
    """Milliseconds per step of a P-member population by part (step_arithmetic.step_breakdown)."""
    from step_arithmetic import step_breakdown

    with tempfile.TemporaryDirectory() as root:
        population = _filled_population(root, members, warmup, warmup + 2 * frames, dropout, overrides)
        parts = step_breakdown(population, frames, min(warmup, 100))
        population.collector.shutdown()
    return parts


def measure_updates_only(
    members: int, frames: int, warmup: int, dropout: bool, overrides: tuple[str, ...] = ()
) -> dict[str, float]:
    """P x ``frames`` / the time of ``frames`` calls of the trainer's ``learn()`` on a filled replay."""
    with tempfile.TemporaryDirectory() as root:
        population = _filled_population(root, members, warmup, warmup, dropout, overrides)
        for _ in range(min(warmup, 100)):  # first calls allocate; the replay does not change from here on
            population.learn()
        start = time.perf_counter()
        for _ in range(frames):
            population.learn()
        elapsed = time.perf_counter() - start
        population.collector.shutdown()
    rate = members * frames * population.num_envs / elapsed
    return {"agent_steps_per_second": rate, **_limit(population.cfg, members)}


def run_one(
    kind: str, members: int, frames: int, warmup: int, dropout: bool, precision: str, overrides: tuple[str, ...] = ()
) -> dict[str, float]:
    """One measurement in a fresh process; adds its peak resident memory."""
    import torch

    torch.set_num_threads(1)
    torch.set_float32_matmul_precision(precision)
    measure = {
        "sb3": measure_sb3,
        "population": measure_population,
        "updates": measure_updates_only,
        "breakdown": measure_breakdown,
    }[kind]
    result = measure(frames, warmup) if kind == "sb3" else measure(members, frames, warmup, dropout, overrides)
    result["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 5, 10, 30])
    parser.add_argument("--frames", type=int, default=3000, help="frames per member, measured after the warm-up")
    parser.add_argument("--warmup", type=int, default=1000)
    parser.add_argument("--no-dropout", action="store_true")
    parser.add_argument(
        "--updates-only", type=int, nargs="*", default=[], metavar="P", help="populations to time learning alone"
    )
    parser.add_argument(
        "--matmul-precision",
        default="highest",
        choices=["highest", "high", "medium"],
        help="torch.set_float32_matmul_precision for every measurement (benchmarks/matmul_precision.py)",
    )
    parser.add_argument(
        "--override", action="append", default=[], help="a config override for every population (repeatable)"
    )
    parser.add_argument(
        "--numerics", nargs="+", default=["portable"], choices=["portable", "fast"], help="tb3rl.numerics modes"
    )
    parser.add_argument("--breakdown", type=int, nargs="*", default=[], metavar="P", help="populations to break down")
    parser.add_argument("--protocol-agent-steps", type=float, default=8.40e6, help="0: no protocol forecast")
    parser.add_argument("--cores", type=int, default=2, help="population processes side by side (one a core)")
    parser.add_argument("--one", nargs=2, metavar=("KIND", "P"), help=argparse.SUPPRESS)  # a child process
    args = parser.parse_args()
    if min(args.sizes + args.updates_only + args.breakdown, default=1) < 1 or args.frames < 1 or args.warmup < 0:
        parser.error("--sizes, --updates-only and --frames must be at least 1, --warmup at least 0")
    if args.cores < 1 or not 0 <= args.protocol_agent_steps < float("inf"):
        parser.error("--cores must be at least 1 and --protocol-agent-steps a finite number at least 0")
    if args.one:
        from tb3rl.numerics import pin_numerics

        pin_numerics()  # the mode the parent put in TB3RL_NUMERICS, before torch loads
        kind, members = args.one[0], int(args.one[1])
        dropout, overrides = not args.no_dropout, tuple(args.override)
        one = run_one(kind, members, args.frames, args.warmup, dropout, args.matmul_precision, overrides)
        print(json.dumps(one))
        return
    rows = _run_children(args)
    _print_rates([row for row in rows if row[1] != "breakdown"])
    if args.protocol_agent_steps > 0:
        _print_protocol([row for row in rows if row[1] == "population"], args.protocol_agent_steps, args.cores)
    for mode, _, members, parts in (row for row in rows if row[1] == "breakdown"):
        print(f"\none step of a population of {members} ({mode} numerics), ms:")
        for part, ms in parts.items():
            if part != "peak_rss_mib":
                print(f"  {part:<34}{ms:>8.2f}")


def _run_children(args: argparse.Namespace) -> list[tuple[str, str, int, dict[str, float]]]:
    """Every measurement in its own process, each numerics mode pinned before torch loads there."""
    rows = []
    jobs = [("sb3", 1)] + [("population", p) for p in args.sizes] + [("updates", p) for p in args.updates_only]
    jobs += [("breakdown", p) for p in args.breakdown]
    for mode, (kind, members) in ((m, job) for job in jobs for m in args.numerics):
        command = [sys.executable, __file__, "--one", kind, str(members), f"--frames={args.frames}"]
        command += [f"--warmup={args.warmup}", f"--matmul-precision={args.matmul_precision}"]
        command += ["--no-dropout"] if args.no_dropout else []
        command += [f"--override={override}" for override in args.override]
        child = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "TB3RL_NUMERICS": mode})
        if child.returncode != 0:  # the child's last line says why (a one-line error or a traceback's end)
            sys.exit(f"{kind} P={members}: {(child.stderr.strip().splitlines() or ['failed'])[-1]}")
        rows.append((mode, kind, members, json.loads(child.stdout.strip().splitlines()[-1])))
    return rows


def _print_rates(rows: list[tuple[str, str, int, dict[str, float]]]) -> None:
    sb3 = {mode: result["agent_steps_per_second"] for mode, kind, _, result in rows if kind == "sb3"}
    names = {"sb3": "Stable-Baselines3 DQN", "population": "tb3rl population P={}", "updates": "  updates only P={}"}
    header = f"{'trainer':<26}{'numerics':>10}{'agent-steps/s':>15}{'x SB3':>8}{'limit':>8}{'of limit':>9}"
    print(header + f"{'GFLOP/s':>9}{'peak MiB':>10}")
    for mode, kind, members, result in rows:
        rate, label = result["agent_steps_per_second"], names[kind].format(members)
        limit = result.get("limit_agent_steps_per_second")
        share = f"{rate / limit:>8.0%} {result['product_gflops']:>8.1f}" if limit else f"{'':>9}{'':>9}"
        limit_text = f"{limit:>8.0f}" if limit else f"{'':>8}"
        memory = result["peak_rss_mib"]
        print(f"{label:<26}{mode:>10}{rate:>15.0f}{rate / sb3[mode]:>8.2f}{limit_text}{share}{memory:>10.0f}")


def _print_protocol(rows: list[tuple[str, str, int, dict[str, float]]], agent_steps: float, cores: int) -> None:
    print(f"\nthe protocol's {agent_steps / 1e6:.2f} M agent-steps on {cores} cores, minutes:")
    print(f"{'population':<26}{'numerics':>10}{'at its rate':>13}{'at the limit':>14}")
    for mode, _, members, result in rows:
        at_rate = agent_steps / (cores * result["agent_steps_per_second"]) / 60
        at_limit = agent_steps / (cores * result["limit_agent_steps_per_second"]) / 60
        print(f"{f'P={members}':<26}{mode:>10}{at_rate:>13.0f}{at_limit:>14.0f}")


if __name__ == "__main__":
    main()
