"""Factories that turn config nodes into TorchRL components (the torchrl sota-implementations style).

Shapes always come from the environment's specs, never from hand-typed numbers.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from dataclasses import dataclass

import torch
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import Compose, EnvBase, InitTracker, RewardSum, StepCounter, TransformedEnv
from torchrl.modules import MLP, DistributionalQValueActor, NoisyLinear, QValueActor
from torchrl.modules.models import DuelingMlpDQNet
from torchrl.objectives import DistributionalDQNLoss, DQNLoss, HardUpdate, LossModule, SoftUpdate
from torchrl.objectives.utils import TargetNetUpdater

from tb3rl.config import AlgoConfig, NetworkConfig, OptimConfig
from tb3rl.envs.nav_env import NavEnv
from tb3rl.errors import ConfigError

# what the loss reads from a transition; the rest (poses, goals, flags) stays out of the buffer
TRANSITION_KEYS = (
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
)


def resolve_device(name: str) -> torch.device:
    """``auto``, ``cpu``, ``cuda`` or ``cuda:N``; a CUDA device must exist."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError:
        device = None
    if device is None or device.type not in ("cpu", "cuda"):
        raise ConfigError(f"device: '{name}' is not supported (expected auto, cpu, cuda or cuda:N)")
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device: '{name}' was asked for but CUDA is not available (use cpu or auto)")
    return device


def with_episode_stats(env: NavEnv) -> TransformedEnv:
    """InitTracker for the collector, RewardSum and StepCounter for per-episode logging."""
    return TransformedEnv(env, Compose(InitTracker(), RewardSum(), StepCounter()))


def make_q_network(config: NetworkConfig, num_inputs: int, num_actions: int, atoms: int = 0) -> nn.Module:
    """An MLP with the authors' layout: dropout only before the output layer; or the same hidden
    layers under a dueling head (Wang et al. 2016)."""
    activation = activation_class(config.activation)
    if not config.hidden_sizes:
        raise ConfigError("network.hidden_sizes: expected at least one hidden layer")
    *inner, last = config.hidden_sizes
    # noise in training mode only (acting and learning); the test protocol (eval mode) uses the means
    layer = functools.partial(NoisyLinear, use_exploration_type=False) if config.noisy else nn.Linear
    if config.head == "dueling":
        features = {"in_features": num_inputs, "num_cells": list(inner), "out_features": last, "layer_class": layer}
        return DuelingMlpDQNet(
            num_actions,
            mlp_kwargs_feature={**features, "activation_class": activation, "activate_last_layer": True},
            mlp_kwargs_output={"in_features": last, "depth": 0, "layer_class": layer},  # value, advantage
        )
    body = MLP(
        in_features=num_inputs,
        out_features=last,
        num_cells=inner,
        activation_class=activation,
        activate_last_layer=True,
        layer_class=layer,
    )
    layers: list[nn.Module] = [body]
    if config.dropout > 0:
        layers.append(nn.Dropout(config.dropout))
    if atoms:  # a distribution over the support per action: [..., atoms, actions], as TorchRL's C51 actor reads
        layers += [layer(last, atoms * num_actions), nn.Unflatten(-1, (atoms, num_actions))]
    else:
        layers.append(layer(last, num_actions))
    return nn.Sequential(*layers)


def activation_class(name: str) -> type[nn.Module]:
    """A torch.nn activation by case-insensitive name (network.activation)."""
    activations = {n.lower(): getattr(nn, n) for n in ("ReLU", "Tanh", "ELU", "GELU", "SiLU", "LeakyReLU")}
    activation = activations.get(name.lower())
    if activation is None:
        raise ConfigError(f"network.activation: unknown activation '{name}' (expected one of {sorted(activations)})")
    return activation


def make_actor(
    config: NetworkConfig, env: EnvBase, device: torch.device, algo: AlgoConfig | None = None
) -> QValueActor | DistributionalQValueActor:
    """The greedy actor over the Q-network; with ``algo.loss.distributional``, TorchRL's C51 actor."""
    spec = env.action_spec_unbatched
    num_inputs = env.observation_spec["observation"].shape[-1]
    if algo is not None and algo.loss.distributional:
        support = algo.support
        network = make_q_network(config, num_inputs, spec.n, atoms=support.atoms)
        values = torch.linspace(support.v_min, support.v_max, support.atoms, device=device)
        return DistributionalQValueActor(
            network.to(device), in_keys=["observation"], spec=spec.to(device), support=values
        )
    network = make_q_network(config, num_inputs, spec.n)
    return QValueActor(network.to(device), in_keys=["observation"], spec=spec.to(device))


def make_loss(config: AlgoConfig, actor: QValueActor) -> DQNLoss | DistributionalDQNLoss:
    if config.loss.distributional:
        return DistributionalDQNLoss(actor, gamma=config.gamma, delay_value=config.loss.delay_value)
    loss = DQNLoss(
        actor,
        loss_function=config.loss.loss_function,
        delay_value=config.loss.delay_value,
        double_dqn=config.loss.double_dqn,
    )
    loss.make_value_estimator("td0", gamma=config.gamma)
    return loss


@dataclass
class LossParts:
    """One member's TorchRL modules for ``train.learner=torchrl``: ``acting`` explores (dropout, noise, SAC's
    samples); ``greedy`` is the test protocol's actor and the one a checkpoint's ``actor`` holds."""

    acting: TensorDictModuleBase
    greedy: TensorDictModule
    loss: LossModule
    updater: TargetNetUpdater | None  # None: no target network (PPO)
    optimizer: torch.optim.Optimizer
    actor_every: int = 1  # TD3's policy delay: updates between the actor's (and the targets') steps


def make_q_parts(
    algo: AlgoConfig, network: NetworkConfig, optim: OptimConfig, env: EnvBase, device: torch.device
) -> LossParts:
    """A Q-learning member: one actor acts (epsilon-greedy around it) and is the greedy one."""
    return q_parts(algo, optim, make_actor(network, env, device, algo))


def q_parts(algo: AlgoConfig, optim: OptimConfig, actor: QValueActor | DistributionalQValueActor) -> LossParts:
    """The loss, target updater and Adam of a Q-learning member around its actor."""
    loss = make_loss(algo, actor)
    return LossParts(actor, actor, loss, make_target_updater(algo, loss), make_optimizer(optim, loss.parameters()))


def make_target_updater(config: AlgoConfig, loss: DQNLoss) -> TargetNetUpdater:
    target = config.target_update
    if target.kind == "hard":
        if target.period < 1:
            raise ConfigError(f"algo.target_update.period: expected >= 1, got {target.period}")
        # torchrl's HardUpdate copies on every (interval + 1)-th step()
        return HardUpdate(loss, value_network_update_interval=target.period - 1)
    if target.kind == "soft":
        if not 0 < target.tau <= 1:
            raise ConfigError(f"algo.target_update.tau: expected 0 < tau <= 1, got {target.tau}")
        return SoftUpdate(loss, tau=target.tau)
    raise ConfigError(f"algo.target_update.kind: unknown '{target.kind}' (expected 'hard' or 'soft')")


def copy_target(loss: DQNLoss) -> None:
    """Hard-copy the online parameters into the target network now (the authors' episode-end copy)."""
    loss.target_value_network_params.data.update_(loss.value_network_params.data)


def make_optimizer(config: OptimConfig, parameters: Iterable[torch.Tensor]) -> torch.optim.Adam:
    """One Adam over ``parameters`` (a loss's: SAC's actor, critics and temperature at one rate, as TorchRL's
    sota SAC steps its three Adams; or a stacked learner's); a parameter without a gradient in an update is
    left alone."""
    return torch.optim.Adam(
        parameters, lr=config.lr, eps=config.eps, weight_decay=config.weight_decay, fused=config.fused
    )


def make_collector(
    env: EnvBase, policy: nn.Module, frames_per_batch: int, device: torch.device, trust_policy: bool = False
) -> Collector:
    """An endless collector writing into one preallocated batch it returns every time (no per-step
    stack and clone) and without trajectory ids, which the replay never reads (what each saves:
    benchmarks/collector_step.py). The trainer copies each batch into the replay before asking for
    the next. `trust_policy` is for a policy that holds no parameters of its own (the population's:
    they live in its learner), which TorchRL would warn it cannot move to the device."""
    return Collector(
        env,
        policy,
        frames_per_batch=frames_per_batch,
        total_frames=-1,
        device=device,
        use_buffers=True,
        return_same_td=True,
        track_traj_ids=False,
        trust_policy=trust_policy,
    )
