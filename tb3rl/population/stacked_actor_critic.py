"""P members' TD3 or DDPG as stacked weights and one update for all of them (``train.learner=stacked``).

TorchRL's ``TD3Loss`` and ``DDPGLoss`` hold one actor and one set of critics; a population would run P of
them one after another (tb3rl.population.loss_learner). Here each member's deterministic actor and each of
its critics are a :class:`~tb3rl.population.stacked.StackedQNetwork` (bias as a weight row, members
aligned, so that a member does not depend on its mates), and the update is those losses' arithmetic over
the stack: TD(0) targets from the target actor (TD3: with clipped policy noise, the smaller of two target
critics), the critics' distance loss summed over critics, the actor's loss as minus the first critic's value
of its action, per-member gradient clipping, one Adam (elementwise, so P optimisers), soft targets, and
TD3's actor and targets every ``policy_delay`` updates. Each member starts from its TorchRL loss module's
weights (tb3rl.training.actor_critic.make_parts) and draws its noise from its own stream, as the
per-member learner does, so the two learners agree to rounding (tests/test_stacked_actor_critic.py).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDictBase
from torch import Tensor, nn
from torchrl.objectives import TD3Loss
from torchrl.objectives.utils import distance_loss
from torchrl.objectives.value.functional import td0_return_estimate

from tb3rl.config import AlgoConfig, ExplorationConfig, OptimConfig
from tb3rl.population.learner import Learner
from tb3rl.population.stacked import StackedQNetwork, adam_member_state, clip_per_member, load_adam_members
from tb3rl.training.factories import LossParts, make_optimizer
from tb3rl.training.nstep import STEPS_KEY


def _linears(params: TensorDictBase) -> nn.Sequential:
    """An MLP's weights and biases (in layer order, as TorchRL's loss holds them) as uninitialised Linear
    layers holding copies, which StackedQNetwork stacks (building them draws no random numbers)."""
    flat = [v for k, v in params.flatten_keys(".").items() if k.endswith((".weight", ".bias"))]
    layers = []
    for weight, bias in zip(flat[::2], flat[1::2], strict=True):
        linear = nn.utils.skip_init(nn.Linear, weight.shape[1], weight.shape[0], device=weight.device)
        linear.weight, linear.bias = nn.Parameter(weight.detach().clone()), nn.Parameter(bias.detach().clone())
        layers.append(linear)
    return nn.Sequential(*layers)


class StackedActorCriticLearner(Learner):
    """Online and target actors and critics, Adam and the TD3 / DDPG update of P members at equal progress.

    Member p's draws (its exploration noise while acting, TD3's target policy noise) come from
    ``streams[p]``, in the order TorchRL's modules draw them from the global generator."""

    def __init__(
        self,
        parts: Sequence[LossParts],
        algo: AlgoConfig,
        optim: OptimConfig,
        exploration: ExplorationConfig,
        streams: Sequence[torch.Generator],
        activation: type[nn.Module],
        bounds: tuple[Tensor, Tensor],
    ) -> None:
        """``parts``: each member's TorchRL modules (make_parts), whose weights the stack starts from;
        ``bounds``: the command range (low, high) the actor's command is clipped to."""
        losses = [p.loss for p in parts]
        self.td3 = isinstance(losses[0], TD3Loss)
        super().__init__(len(parts), exploration, losses[0].actor_network_params.device)
        self.algo, self.optim_cfg, self.streams, self.actor_every = algo, optim, streams, parts[0].actor_every
        self.low, self.high = bounds
        squash = parts[0].greedy.module[1]  # SquashedCommand: tanh into [low, high]
        self.spread, self.middle = squash.spread, squash.middle
        self.template = copy.deepcopy(parts[0].greedy)  # the layout actor_state writes
        ac, largest = algo.actor_critic, float(self.high.abs().max())
        self.exploration_noise = ac.exploration_noise * largest
        self.policy_noise, self.noise_clip = ac.policy_noise * largest, ac.noise_clip * largest

        def stack(name: str, critic: int | None = None) -> StackedQNetwork:
            tds = [getattr(loss, name) if critic is None else getattr(loss, name)[critic] for loss in losses]
            return StackedQNetwork([_linears(td) for td in tds], activation, 0.0)

        critic = "qvalue_network_params" if self.td3 else "value_network_params"
        critics = range(losses[0].num_qvalue_nets) if self.td3 else [None]
        self.actor = stack("actor_network_params")
        self.critics = nn.ModuleList(stack(critic, c) for c in critics)
        targets = [stack("target_actor_network_params"), *(stack("target_" + critic, c) for c in critics)]
        self.actor_params = list(self.actor.parameters())
        self.params = [*self.actor_params, *self.critics.parameters()]
        self.target = [w.detach() for network in targets for w in network.parameters()]
        self.optimizer = make_optimizer(optim, self.params)

    # ------------------------------------------------------------------ acting

    def command(self, observation: Tensor, weights: Sequence[Tensor] | None = None) -> Tensor:
        """[P, B, commands]: the deterministic actor's command (``weights``: the target's, or some members')."""
        return torch.tanh(self.actor(observation, None, weights)) * self.spread + self.middle

    def value(
        self, critic: int, action: Tensor, observation: Tensor, weights: Sequence[Tensor] | None = None
    ) -> Tensor:
        """[P, B]: a critic's value of (action, observation), concatenated as TorchRL's MLP concatenates its
        ``in_keys`` (action first)."""
        return self.critics[critic](torch.cat((action, observation), -1), None, weights).squeeze(-1)

    def _normal(self, shape: tuple[int, ...]) -> Tensor:
        """[P, *shape] standard normals, each member's from its own stream."""
        return torch.stack([torch.randn(shape, generator=s, device=s.device) for s in self.streams])

    def acting_actions(self, observation: Tensor, draws: Tensor) -> Tensor:
        """The actor's command plus Gaussian exploration noise, clipped into range (AdditiveGaussianModule)."""
        command = self.command(observation)
        noise = self._normal(tuple(command.shape[1:])) * self.exploration_noise
        return torch.clamp(command + noise, self.low, self.high)

    def greedy_actions(self, observation: Tensor, members: Tensor) -> Tensor:
        return self.command(observation, [w.detach()[members] for w in self.actor_params])

    # ------------------------------------------------------------------ learning

    def _weights(self, network: int) -> list[Tensor]:
        """The target weights of network ``network`` (0: the actor, then the critics)."""
        sizes = [len(self.actor_params), *(len(list(c.parameters())) for c in self.critics)]
        start = sum(sizes[:network])
        return self.target[start : start + sizes[network]]

    def critic_loss(self, batch: TensorDictBase) -> Tensor:
        """[P, B]: the critics' distance loss to the TD(0) target, summed over critics (TD3Loss.value_loss,
        DDPGLoss.loss_value); TD3's target policy noise is drawn first, as TorchRL draws it."""
        observation, action, nxt = batch["observation"], batch["action"], batch["next"]
        noise = None
        if self.td3:
            noise = (self._normal(tuple(action.shape[1:])) * self.policy_noise).clamp(-self.noise_clip, self.noise_clip)
        with torch.no_grad():
            next_action = self.command(nxt["observation"], self._weights(0))
            if noise is not None:
                next_action = (next_action + noise).clamp(self.low, self.high)
            next_values = [
                self.value(c, next_action, nxt["observation"], self._weights(c + 1)) for c in range(len(self.critics))
            ]
            next_value = torch.stack(next_values).min(0).values if self.td3 else next_values[0]
            gamma = self.algo.gamma ** batch[STEPS_KEY] if self.algo.n_step > 1 else self.algo.gamma
            target = td0_return_estimate(gamma, next_value[..., None], nxt["reward"], nxt["terminated"]).squeeze(-1)
        values = torch.stack([self.value(c, action, observation) for c in range(len(self.critics))])
        return distance_loss(values, target.expand_as(values), self.algo.loss.loss_function).sum(0)

    def actor_loss(self, batch: TensorDictBase) -> Tensor:
        """[P, B]: minus the first critic's value (its weights held fixed) of the actor's command."""
        observation = batch["observation"]
        fixed = [w.detach() for w in self.critics[0].parameters()]
        return -self.value(0, self.command(observation), observation, fixed)

    def update(self, batch: TensorDictBase, keep: Tensor | None, weights: Tensor | None = None) -> Tensor:
        """One gradient step of every member: critics every update, the actor and the targets every
        ``actor_every``-th (TD3's delay; DDPG's every one); [P] losses, the terms' sum as TorchRL's."""
        moves_actor = self.updates % self.actor_every == 0
        loss = self.critic_loss(batch).mean(-1)
        if moves_actor:
            loss = self.actor_loss(batch).mean(-1) + loss
        self.optimizer.zero_grad(set_to_none=True)  # an actor without a gradient is not stepped
        loss.sum().backward()
        if self.optim_cfg.max_grad_norm is not None:
            clip_per_member([p.grad for p in self.params if p.grad is not None], self.optim_cfg.max_grad_norm)
        self.optimizer.step()
        if moves_actor:
            with torch.no_grad():  # TorchRL's SoftUpdate: target.lerp_(online, 1 - eps), eps = 1 - tau
                torch._foreach_lerp_(self.target, self.params, 1 - (1 - self.algo.target_update.tau))
        self.updates += 1
        return loss.detach()

    def copy_targets(self, members: Tensor) -> None:
        """The targets of ``members`` set to their online weights."""
        with torch.no_grad():
            for target, online in zip(self.target, self.params, strict=True):
                target.index_copy_(0, members, online.detach().index_select(0, members))

    # ------------------------------------------------------------------ state

    def actor_state(self, member: int) -> dict[str, Tensor]:
        return self.actor.member_state(member, self.template)

    def member_state(self, member: int) -> dict[str, Any]:
        return {
            "network": [param.detach()[member].clone() for param in self.params],
            "target": [target[member].clone() for target in self.target],
            "optimizer": adam_member_state(self.optimizer, self.params, member),
            "epsilon": self.epsilon[member].clone(),
            "updates": self.updates,
        }

    def load_members(self, states: Sequence[dict[str, Any]]) -> None:
        with torch.no_grad():
            for i, (param, target) in enumerate(zip(self.params, self.target, strict=True)):
                param.copy_(torch.stack([s["network"][i] for s in states]))
                target.copy_(torch.stack([s["target"][i] for s in states]))
        load_adam_members(self.optimizer, [s["optimizer"] for s in states])
        self.epsilon = torch.stack([s["epsilon"] for s in states]).to(self.epsilon.device)
        self.updates = states[0]["updates"]
