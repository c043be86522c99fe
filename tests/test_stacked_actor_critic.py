"""The stacked SAC, TD3, DDPG and discrete SAC update against the same members updated one by one with TorchRL's
loss modules."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from tb3rl.envs.nav_env import make_env
from tb3rl.population.loss_learner import LossModuleLearner
from tb3rl.population.stacked_actor_critic import StackedActorCriticLearner, _linears
from tb3rl.population.trainer import STACKED_LEARNERS
from tb3rl.training import actor_critic
from tb3rl.training.nstep import STEPS_KEY

from .helpers import compose_run

MEMBERS, BATCH = 3, 32


def _batch(g: torch.Generator, n_step: int, space: object) -> TensorDict:
    """Random transitions of every member: commands in range, or indices of the discrete actions."""
    shape = (MEMBERS, BATCH)
    if hasattr(space, "low"):
        action = space.low + torch.rand(*shape, space.low.numel(), generator=g) * (space.high - space.low)
    else:
        action = torch.randint(space.n, shape, generator=g)
    batch = TensorDict(
        {
            "observation": torch.randn(*shape, 26, generator=g),
            "action": action,
            ("next", "observation"): torch.randn(*shape, 26, generator=g),
            ("next", "reward"): torch.randn(*shape, 1, generator=g),
            ("next", "terminated"): torch.rand(*shape, 1, generator=g) < 0.2,
        },
        batch_size=shape,
    )
    batch["next", "done"] = batch["next", "terminated"]
    if n_step > 1:
        batch[STEPS_KEY] = torch.randint(1, n_step + 1, (*shape, 1), generator=g).float()
    return batch


def _streams() -> list[torch.Generator]:
    return [torch.Generator().manual_seed(10 + p) for p in range(MEMBERS)]


@pytest.mark.parametrize(
    "overrides",
    [
        ["algo=td3"],
        ["algo=td3", "optim.max_grad_norm=0.5", "algo.n_step=3"],
        ["algo=ddpg", "optim.max_grad_norm=0.5"],  # with its weight decay (and TD3 its Adam eps)
        ["algo=sac", "optim.max_grad_norm=0.5"],
        ["algo=sac", "algo.n_step=3", "algo.actor_critic.alpha_init=0.2"],
        ["algo=sac", "env.actions=twist"],  # [linear, angular] commands, each its own range
        ["algo=td3", "env.actions=twist"],
        ["algo=sac_discrete", "optim.max_grad_norm=0.5"],  # exact expectations over the five actions
        ["algo=sac_discrete", "algo.n_step=3", "algo.actor_critic.alpha_init=0.2"],
    ],
)
def test_stacked_update_equals_each_members_torchrl_loss(overrides: list[str]) -> None:
    """Acting, greedy commands, losses, online and target weights after six updates (TD3: three actor and
    target steps, six critic steps; SAC: its temperature too; clipped gradients, n-step targets) agree to
    rounding."""
    cfg = compose_run(overrides)
    env = make_env("first", num_envs=1, actions=cfg.env.actions)
    parts = []
    for seed in range(MEMBERS):
        torch.manual_seed(seed)
        parts.append(actor_critic.make_parts(cfg.algo, cfg.network, cfg.optim, env, torch.device("cpu")))
    space, loss = env.action_spec_unbatched.space, cfg.algo.actor_critic.loss
    bounds = (space.low, space.high) if loss != "sac_discrete" else None
    learner = STACKED_LEARNERS.get(loss, StackedActorCriticLearner)
    stacked = learner(parts, cfg.algo, cfg.optim, cfg.exploration, _streams(), torch.nn.ReLU, bounds)
    reference = LossModuleLearner(parts, cfg.network, cfg.optim, cfg.exploration, _streams())
    g = torch.Generator().manual_seed(1)
    for _ in range(6):
        batch = _batch(g, cfg.algo.n_step, space)
        acting = stacked.acting_actions(batch["observation"], torch.empty(MEMBERS, BATCH, 0))
        assert torch.allclose(acting, reference.acting_actions(batch["observation"], None), atol=1e-5)
        if bounds is not None:
            assert (space.low <= acting).all() and (acting <= space.high).all()
        losses = stacked.update(batch, None)
        assert torch.allclose(losses, reference.update(batch, None), rtol=1e-4, atol=1e-5)
    members = torch.tensor([2, 0])
    greedy = stacked.greedy_actions(batch["observation"][:2], members)
    assert torch.allclose(greedy, reference.greedy_actions(batch["observation"][:2], members), atol=1e-5)
    for p, part in enumerate(parts):
        _same_member(stacked, part.loss, p)
        for key, value in part.greedy.state_dict().items():
            assert torch.allclose(stacked.actor_state(p)[key], value, atol=1e-5), (p, key)


def _same_member(stacked: StackedActorCriticLearner, loss: torch.nn.Module, p: int) -> None:
    """Member p's critics, their targets (and TD3/DDPG's target actor, SAC's temperature) as TorchRL's
    loss module holds them; the targets have moved, but not onto the online weights."""
    several = stacked.loss_kind != "ddpg"
    name = "qvalue_network_params" if several else "value_network_params"
    for c, critic in enumerate(stacked.critics):
        params = getattr(loss, name)[c] if several else getattr(loss, name)
        for key, value in critic.member_state(p, _linears(params)).items():
            assert torch.allclose(value, _linears(params).state_dict()[key], atol=1e-5), (p, c, key)
        target = getattr(loss, "target_" + name)
        first_layer = (target[c] if several else target)["module", "0", "weight"].T
        assert torch.allclose(stacked.target_critics[c][0][p, : len(first_layer)], first_layer, atol=1e-5)
        assert not torch.allclose(first_layer, params["module", "0", "weight"].T, atol=1e-4)
    if stacked.target_actor:
        first_layer = loss.target_actor_network_params["module", "0", "0", "weight"].T
        assert torch.allclose(stacked.target_command[0][p, :26], first_layer, atol=1e-5)
    else:
        assert torch.allclose(stacked.log_alpha[p], loss.log_alpha, atol=1e-6) and loss.log_alpha != 0
