"""One DQN update of tb3rl's TorchRL pipeline, compiled three ways: CPU time per update.

Same network, loss (torchrl ``DQNLoss``), fused Adam and batch 64 as ``train.learner=torchrl``, on
batches of real first-world transitions (random actions); no environment or replay buffer in the
loop. Prints milliseconds of the process's CPU time (``time.process_time``, robust to other jobs on
the cores) per update.

    python benchmarks/update_step.py [--updates 500] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import torch
from tensordict import TensorDictBase

from tb3rl.config import compose_config
from tb3rl.envs.config import env_config_from
from tb3rl.envs.nav_env import NavEnv
from tb3rl.training import factories
from tb3rl.worlds import world_from_config

VARIANTS = ("loss compiled", "whole update compiled", "whole update, compiled autograd")


def make_update(variant: str) -> tuple[Callable[[TensorDictBase], None], list[TensorDictBase]]:
    """A fresh pipeline (seed 0) and its update function; 8 batches of 64 real transitions."""
    cfg = compose_config(["algo=dqn", "network.dropout=0"])
    torch.manual_seed(0)
    env = NavEnv(world_from_config(cfg.world), env_config_from(cfg), num_envs=1, seed=0)
    actor = factories.make_actor(cfg.network, env, torch.device("cpu"))
    loss = factories.make_loss(cfg.algo, actor)
    optimizer = factories.make_optimizer(cfg.optim, loss.parameters())
    rollout = env.rollout(512, break_when_any_done=False).reshape(-1)
    batches = [rollout[i * 64 : (i + 1) * 64].clone() for i in range(8)]

    loss_only = variant == VARIANTS[0]
    loss_fn = torch.compile(loss) if loss_only else loss

    def update(sample: TensorDictBase) -> None:
        losses = loss_fn(sample)
        optimizer.zero_grad(set_to_none=True)
        losses["loss"].backward()
        optimizer.step()

    return (update if loss_only else torch.compile(update)), batches


def time_updates(
    variant: str, update: Callable[[TensorDictBase], None], batches: list[TensorDictBase], count: int
) -> float:
    """CPU milliseconds per update over ``count`` updates (the first call of a variant compiles)."""
    torch._dynamo.config.compiled_autograd = variant == VARIANTS[2]
    start = time.process_time()
    for i in range(count):
        update(batches[i % len(batches)])
    return (time.process_time() - start) / count * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--updates", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, 1 thread; CPU ms per update, {args.repeats} x {args.updates} updates")
    updates = {variant: make_update(variant) for variant in VARIANTS}
    for variant, (update, batches) in updates.items():
        time_updates(variant, update, batches, 60)  # compile and warm up
    # round-robin repeats, so that load from other jobs falls on every variant alike
    timings: dict[str, list[float]] = {variant: [] for variant in VARIANTS}
    for _ in range(args.repeats):
        for variant, (update, batches) in updates.items():
            timings[variant].append(time_updates(variant, update, batches, args.updates))
    for variant, values in timings.items():
        print(f"{variant:34s} " + "  ".join(f"{t:.2f}" for t in values))


if __name__ == "__main__":
    main()
