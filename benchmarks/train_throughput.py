"""Training throughput: tb3rl against Stable-Baselines3 DQN, identical hyperparameters, one run.

Both train DQN (SB3 has no double DQN, so tb3rl runs ``algo=dqn``) on ``tb3rl/TurtleBot3Nav-v0``
(first world) with the authors' settings: batch 64, one gradient step per environment step, Adam
2.5e-4, gamma 0.99, 1M buffer, learning starts at 64, target copy every 2000 steps, a 256x256 ReLU
MLP (no dropout: SB3's MlpPolicy has none).
tb3rl runs as ``launch/run.py`` does (a population of one), with each learner (``train.learner``).
Prints env-steps/s (updates included) after a warm-up, and the ratio to SB3.

    python benchmarks/train_throughput.py [--frames 4000] [--warmup 1000]
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from tb3rl.config import compose_config
from tb3rl.training.job import train_job
from tb3rl.training.plots import read_scalar_csv


def sb3_steps_per_second(frames: int, warmup: int) -> float:
    import gymnasium as gym
    from stable_baselines3 import DQN

    import tb3rl

    env = gym.make(tb3rl.GYM_ID, world="first")
    model = DQN(
        "MlpPolicy",
        env,
        learning_rate=2.5e-4,
        buffer_size=1_000_000,
        learning_starts=64,
        batch_size=64,
        gamma=0.99,
        train_freq=1,
        gradient_steps=1,
        target_update_interval=2000,
        exploration_fraction=0.01,
        exploration_final_eps=0.05,
        policy_kwargs={"net_arch": [256, 256]},
        device="cpu",
        seed=0,
        verbose=0,
    )
    model.learn(total_timesteps=warmup)
    start = time.perf_counter()
    model.learn(total_timesteps=frames, reset_num_timesteps=False)
    rate = frames / (time.perf_counter() - start)
    return rate


def tb3rl_steps_per_second(frames: int, warmup: int, extra: list[str]) -> float:
    with tempfile.TemporaryDirectory() as run_dir:
        cfg = compose_config(
            [
                "algo=dqn",
                "network.dropout=0",
                "train.episodes=null",
                f"train.frames={frames + warmup}",
                "train.progress=false",
                f"train.log_every_frames={max(frames // 8, 100)}",
                "train.checkpoint_every_episodes=0",
                "eval.trials_per_goal=1",
                f"run_dir={run_dir}",
                *extra,
            ]
        )
        train_job(cfg)
        steps, rates = read_scalar_csv(Path(run_dir) / "csv/scalars/train/steps_per_second.csv")
        return float(np.mean(rates[steps > warmup]))


def bare_update_rate(updates: int, one_graph: bool = False) -> float:
    """Updates/s of the same DQN update in plain PyTorch, no environment, buffer or TorchRL: the
    ceiling of any UTD-1 trainer of this network on this machine (written out only to measure it).

    ``one_graph`` computes the gradients with ``torch.func.grad`` under ``torch.compile``, so forward
    and backward are one compiled graph with no autograd engine in between: the lowest-overhead
    update we know how to write here (fused Adam still steps outside it).
    """

    def q_net() -> torch.nn.Module:
        nn = torch.nn
        return nn.Sequential(nn.Linear(26, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 5))

    online, target = q_net(), q_net().requires_grad_(False)
    optimizer = torch.optim.Adam(online.parameters(), lr=2.5e-4, fused=True)
    generator = torch.Generator().manual_seed(0)
    obs, next_obs = torch.randn(2, 64, 26, generator=generator)
    action = torch.randint(0, 5, (64, 1), generator=generator)
    reward, not_done = torch.randn(64, 1, generator=generator), torch.ones(64, 1)

    def td_target() -> torch.Tensor:
        with torch.no_grad():
            return reward + 0.99 * not_done * target(next_obs).amax(-1, keepdim=True)

    def update() -> None:
        loss = torch.nn.functional.mse_loss(online(obs).gather(-1, action), td_target())
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    params = dict(online.named_parameters())

    def functional_loss(weights: dict[str, torch.Tensor]) -> torch.Tensor:
        q_values = torch.func.functional_call(online, weights, (obs,))
        return torch.nn.functional.mse_loss(q_values.gather(-1, action), td_target())

    gradients = torch.compile(torch.func.grad(functional_loss))

    def update_one_graph() -> None:
        grads = gradients({name: p.detach() for name, p in params.items()})
        for name, p in params.items():
            p.grad = grads[name]
        optimizer.step()

    step = update_one_graph if one_graph else update
    for _ in range(50):
        step()
    start = time.perf_counter()
    for _ in range(updates):
        step()
    return updates / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=4000)
    parser.add_argument("--warmup", type=int, default=1000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(
        f"machine: {platform.processor() or platform.machine()}, {torch.get_num_threads()} torch thread(s), "
        f"torch {torch.__version__}"
    )
    rows = [("stable-baselines3 DQN (1 env)", sb3_steps_per_second(args.frames, args.warmup))]
    variants = {
        "tb3rl, stacked learner, 1 env": [],
        "tb3rl, torchrl learner, 1 env": ["train.learner=torchrl"],
        "tb3rl, stacked learner, 8 envs": ["train.num_envs=8", "algo.target_update.copy_on_episode_end=false"],
        "tb3rl, torchrl learner, 8 envs": [
            "train.learner=torchrl",
            "train.num_envs=8",
            "algo.target_update.copy_on_episode_end=false",
        ],
    }
    for name, extra in variants.items():
        rows.append((name, tb3rl_steps_per_second(args.frames, args.warmup, extra)))
    for name, one_graph in (("bare PyTorch update only (ceiling)", False), ("bare, fwd+bwd one compiled graph", True)):
        rows.append((name, bare_update_rate(args.frames, one_graph)))
    baseline = rows[0][1]
    print(f"\n{'trainer':36s} {'env-steps/s':>12s} {'vs SB3':>7s}  (one update a step: updates/s the same)")
    for name, rate in rows:
        print(f"{name:36s} {rate:12.0f} {rate / baseline:6.2f}x")


if __name__ == "__main__":
    main()
