"""Training agent-steps/s of each algorithm of the actor-critic study beside DDQN, and the study's core-hours.

An entry of ``--algos`` is an algo name, or ``name:learner`` for another ``train.learner`` than its YAML's
(``td3:torchrl``: TD3 through TorchRL's loss module per member, beside its stacked default). Each algorithm
trains ``--frames`` frames in the first world as a population of ``--members`` (its YAML's settings), at
each of ``--threads`` (``train.torch_threads``), one after another in this process; the rate counts the
training loop only (timing.json). The study's estimate: ``--runs`` runs an algorithm of ``--steps-per-run``
agent-steps each (default: the mean of the paper protocol's 30 DQN/DDQN runs, docs/results/paper_more_seeds/),
at each algorithm's rate.

    python benchmarks/actor_critic.py [--algos ddqn sac td3 td3:torchrl ...] [--frames 3000] [--members 1] \
        [--threads 1 2]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

PAPER_AGENT_STEPS = 8_400_000  # the 30 runs of docs/results/paper_more_seeds/
PAPER_RUNS = 30


def agent_steps_per_second(entry: str, frames: int, members: int, threads: int, folder: Path) -> float:
    from tb3rl.config import compose_config
    from tb3rl.population import train_population

    algo, _, learner = entry.partition(":")
    overrides = [f"train.learner={learner}"] if learner else []
    overrides += [f"train.torch_threads={threads}"]
    overrides += ["world=first", "train.episodes=null", f"train.frames={frames}", "train.progress=false"]
    overrides += ["eval.trials_per_goal=1", "train.checkpoint_every_episodes=0"]
    cfgs = [
        compose_config([f"algo={algo}", f"seed={seed}", *overrides, f"run_dir={folder / f'{entry}_{threads}_{seed}'}"])
        for seed in range(1, members + 1)
    ]
    train_population(cfgs)
    timing = json.loads((folder / f"{entry}_{threads}_1" / "timing.json").read_text())
    return members * frames / timing["train_seconds_this_session"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    algos = ["ddqn", "sac", "sac:torchrl", "td3", "td3:torchrl", "ddpg", "ddpg:torchrl", "sac_discrete", "ppo"]
    parser.add_argument("--algos", nargs="+", default=algos)
    parser.add_argument("--frames", type=int, default=3000)
    parser.add_argument("--members", type=int, default=1)
    parser.add_argument("--threads", type=int, nargs="+", default=[1], help="torch threads, each its own row")
    parser.add_argument("--runs", type=int, default=15, help="runs an algorithm in the study (3 worlds x 5 seeds)")
    parser.add_argument("--steps-per-run", type=float, default=PAPER_AGENT_STEPS / PAPER_RUNS)
    args = parser.parse_args()
    if min(args.frames, args.members, args.runs, *args.threads) < 1 or args.steps_per_run <= 0:
        parser.error("--frames, --members, --threads, --runs and --steps-per-run must be positive")
    from tb3rl.numerics import pin_numerics

    pin_numerics()  # the trainer's default BLAS and ATen paths, before torch loads
    rates = {}
    with tempfile.TemporaryDirectory() as folder:
        for algo in args.algos:
            for threads in args.threads:
                rates[algo, threads] = agent_steps_per_second(algo, args.frames, args.members, threads, Path(folder))
    _print_table(rates, args)


def _print_table(rates: dict[tuple[str, int], float], args: argparse.Namespace) -> None:
    """One row an algorithm and thread count; x DDQN against DDQN at the same threads, core-hours
    counting every thread's core."""
    study = f"{args.runs} runs of {args.steps_per_run:,.0f} agent-steps"
    print(f"\n{args.frames} frames, P={args.members}, first world; the study: {study} an algorithm")
    print("| algo | threads | agent-steps/s | x DDQN | x 1 thread | study core-hours |")
    print("|---|---|---|---|---|---|")
    for (algo, threads), rate in rates.items():
        baseline, one = rates.get(("ddqn", threads)), rates.get((algo, 1))
        ratio = f"{rate / baseline:.2f}" if baseline else "-"
        scaling = f"{rate / one:.2f}" if one else "-"
        hours = threads * args.runs * args.steps_per_run / rate / 3600
        print(f"| {algo} | {threads} | {rate:.1f} | {ratio} | {scaling} | {hours:.0f} |")


if __name__ == "__main__":
    main()
