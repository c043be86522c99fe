"""P members' SAC, TD3, DDPG or discrete SAC as stacked weights and one update for all of them
(``train.learner=stacked``).

TorchRL's ``SACLoss``, ``TD3Loss``, ``DDPGLoss`` and ``DiscreteSACLoss`` hold one actor and one set of
critics; a population would run P of them one after another (tb3rl.population.loss_learner). Here each
member's actor and each of its critics are a :class:`~tb3rl.population.stacked.StackedQNetwork` (bias as
a weight row, members aligned, so that a member does not depend on its mates), and the update is those
losses' arithmetic over the stack, with per-member gradient clipping, one Adam (elementwise, so P
optimisers) and soft targets. Each member starts from its TorchRL loss module's weights
(tb3rl.training.actor_critic.make_parts) and draws its noise from its own stream in the order TorchRL's
modules draw it from the global generator, so the two learners agree to rounding
(tests/test_stacked_actor_critic.py).
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDictBase
from tensordict.nn.distributions import NormalParamExtractor
from torch import Tensor, nn
from torchrl.modules import TanhNormal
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
    """Online and target actors and critics, Adam and the TD3 / DDPG update of P members at equal progress:
    TD(0) targets from the target actor (TD3: with clipped policy noise, the smaller of two target critics),
    the critics' distance loss summed over critics, the actor's loss as minus the first critic's value of
    its command, and TD3's actor and targets every ``policy_delay`` updates.

    Member p's draws (its exploration noise while acting, TD3's target policy noise) come from
    ``streams[p]``."""

    target_actor = True  # SAC's targets are its critics only

    def __init__(
        self,
        parts: Sequence[LossParts],
        algo: AlgoConfig,
        optim: OptimConfig,
        exploration: ExplorationConfig,
        streams: Sequence[torch.Generator],
        activation: type[nn.Module],
        bounds: tuple[Tensor, Tensor] | None,
    ) -> None:
        """``parts``: each member's TorchRL modules (make_parts), whose weights the stack starts from;
        ``bounds``: the command range (low, high); None for discrete actions."""
        losses = [p.loss for p in parts]
        super().__init__(len(parts), exploration, losses[0].actor_network_params.device)
        self.algo, self.optim_cfg, self.streams, self.actor_every = algo, optim, streams, parts[0].actor_every
        self.loss_kind = algo.actor_critic.loss
        self.template = copy.deepcopy(parts[0].greedy)  # the layout actor_state writes
        if bounds is not None:
            self._command_layout(parts[0], algo, bounds)

        def stack(name: str, critic: int | None = None) -> StackedQNetwork:
            tds = [getattr(loss, name) if critic is None else getattr(loss, name)[critic] for loss in losses]
            return StackedQNetwork([_linears(td) for td in tds], activation, 0.0)

        several = self.loss_kind != "ddpg"
        critic = "qvalue_network_params" if several else "value_network_params"
        critics = range(losses[0].num_qvalue_nets) if several else [None]
        self.actor = stack("actor_network_params")
        self.actor_params = list(self.actor.parameters())
        self.critics = nn.ModuleList(stack(critic, c) for c in critics)
        self.target_critics = [[w.detach() for w in stack("target_" + critic, c).parameters()] for c in critics]
        target_command = stack("target_actor_network_params").parameters() if self.target_actor else []
        self.target_command = [w.detach() for w in target_command]
        self.params = [*self.actor_params, *self.critics.parameters(), *self.own_parameters(losses)]
        self.target = [*self.target_command, *itertools.chain.from_iterable(self.target_critics)]
        # the online parameters the targets move towards, in the same order
        self.followed = [*(self.actor_params if self.target_actor else []), *self.critics.parameters()]
        self.optimizer = make_optimizer(optim, self.params)

    def _command_layout(self, parts: LossParts, algo: AlgoConfig, bounds: tuple[Tensor, Tensor]) -> None:
        """The command range, the actor's squashing into it and the noise scales (one a command)."""
        self.low, self.high = bounds
        squash = parts.greedy.module[1]  # SquashedCommand: tanh into [low, high]
        self.commands, self.spread, self.middle = squash.width, squash.spread, squash.middle
        ac, half_range = algo.actor_critic, (self.high - self.low) / 2
        self.exploration_noise = ac.exploration_noise * half_range
        self.policy_noise, self.noise_clip = ac.policy_noise * half_range, ac.noise_clip * half_range

    def own_parameters(self, losses: Sequence[Any]) -> list[nn.Parameter]:
        """Stacked parameters of the loss itself (SAC's temperature); none here."""
        return []

    # ------------------------------------------------------------------ acting

    def command(self, observation: Tensor, weights: Sequence[Tensor] | None = None) -> Tensor:
        """[P, B, commands]: the deterministic command (TD3 and DDPG's actor; SAC's tanh of its mean);
        ``weights``: the target's, or some members'."""
        outputs = self.actor(observation, None, weights)[..., : self.commands]
        return torch.tanh(outputs) * self.spread + self.middle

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

    def td_target(self, batch: TensorDictBase, next_value: Tensor) -> Tensor:
        """[P, B]: TorchRL's TD(0) estimate from the next state's value (n-step transitions: gamma^m)."""
        nxt = batch["next"]
        gamma = self.algo.gamma ** batch[STEPS_KEY] if self.algo.n_step > 1 else self.algo.gamma
        return td0_return_estimate(gamma, next_value[..., None], nxt["reward"], nxt["terminated"]).squeeze(-1)

    def critics_loss(self, batch: TensorDictBase, target: Tensor) -> Tensor:
        """[P, B]: the critics' distance loss to ``target``, summed over critics."""
        observation, action = batch["observation"], batch["action"]
        values = torch.stack([self.value(c, action, observation) for c in range(len(self.critics))])
        return distance_loss(values, target.expand_as(values), self.algo.loss.loss_function).sum(0)

    def critic_loss(self, batch: TensorDictBase) -> Tensor:
        """[P, B]: TD3Loss.value_loss, DDPGLoss.loss_value; TD3's target policy noise is drawn first."""
        action, nxt = batch["action"], batch["next"]
        noise = None
        if self.loss_kind == "td3":
            noise = (self._normal(tuple(action.shape[1:])) * self.policy_noise).clamp(-self.noise_clip, self.noise_clip)
        with torch.no_grad():
            next_action = self.command(nxt["observation"], self.target_command)
            if noise is not None:
                next_action = (next_action + noise).clamp(self.low, self.high)
            next_values = [
                self.value(c, next_action, nxt["observation"], weights) for c, weights in enumerate(self.target_critics)
            ]
            next_value = torch.stack(next_values).min(0).values  # DDPG's one critic: its value
            target = self.td_target(batch, next_value)
        return self.critics_loss(batch, target)

    def actor_loss(self, batch: TensorDictBase) -> Tensor:
        """[P, B]: minus the first critic's value (its weights held fixed) of the actor's command."""
        observation = batch["observation"]
        fixed = [w.detach() for w in self.critics[0].parameters()]
        return -self.value(0, self.command(observation), observation, fixed)

    def losses(self, batch: TensorDictBase) -> Tensor:
        """[P]: the sum of the update's loss terms, as the per-member learner sums TorchRL's: the critics'
        every update, the actor's every ``actor_every``-th (TD3's delay; DDPG's every one)."""
        loss = self.critic_loss(batch).mean(-1)
        if self.updates % self.actor_every == 0:
            loss = self.actor_loss(batch).mean(-1) + loss
        return loss

    def update(self, batch: TensorDictBase, keep: Tensor | None, weights: Tensor | None = None) -> Tensor:
        """One gradient step of every member; the targets follow on the actor's steps. [P] losses."""
        moves_actor = self.updates % self.actor_every == 0
        loss = self.losses(batch)
        self.optimizer.zero_grad(set_to_none=True)  # an actor without a gradient is not stepped
        loss.sum().backward()
        if self.optim_cfg.max_grad_norm is not None:
            clip_per_member([p.grad for p in self.params if p.grad is not None], self.optim_cfg.max_grad_norm)
        self.optimizer.step()
        if moves_actor:
            with torch.no_grad():  # TorchRL's SoftUpdate: target.lerp_(online, 1 - eps), eps = 1 - tau
                torch._foreach_lerp_(self.target, self.followed, 1 - (1 - self.algo.target_update.tau))
        self.updates += 1
        return loss.detach()

    def copy_targets(self, members: Tensor) -> None:
        """The targets of ``members`` set to their online weights."""
        with torch.no_grad():
            for target, online in zip(self.target, self.followed, strict=True):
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
            for i, param in enumerate(self.params):
                param.copy_(torch.stack([s["network"][i] for s in states]))
            for i, target in enumerate(self.target):
                target.copy_(torch.stack([s["target"][i] for s in states]))
        load_adam_members(self.optimizer, [s["optimizer"] for s in states])
        self.epsilon = torch.stack([s["epsilon"] for s in states]).to(self.epsilon.device)
        self.updates = states[0]["updates"]


class StackedSACLearner(StackedActorCriticLearner):
    """SACLoss (v2, a learned temperature) over the stack: the TanhNormal policy's reparametrised samples,
    each member's normals from its own stream (the next state's action, then the actor's, as TorchRL draws
    them); targets from the online actor and the smaller target critic less alpha log p; the actor's loss
    alpha log p minus the smaller (fixed) critic; the temperature's -log alpha (log p + target entropy)."""

    target_actor = False

    def own_parameters(self, losses: Sequence[Any]) -> list[nn.Parameter]:
        self.log_alpha = nn.Parameter(torch.stack([loss.log_alpha.detach().clone() for loss in losses]))
        self.target_entropy = float(losses[0].target_entropy)
        self.scale_of = NormalParamExtractor()  # TorchRL's mapping of the actor's outputs to loc and scale
        return [self.log_alpha]

    def policy(self, observation: Tensor) -> TanhNormal:
        """The members' squashed Gaussians over commands [P, B] (the ProbabilisticActor's)."""
        loc, scale = self.scale_of(self.actor(observation))
        return TanhNormal(loc, scale, low=self.low, high=self.high, tanh_loc=False)

    def sample(self, policy: TanhNormal) -> tuple[Tensor, Tensor]:
        """A reparametrised command and its log-probability (TanhNormal.rsample_and_log_prob), the normals
        drawn from each member's stream."""
        root = policy.root_dist
        preimage = root.loc + self._normal(tuple(root.loc.shape[1:])) * root.scale
        transform = policy.transforms[0]
        command = transform(preimage)
        log_prob = policy.base_dist.log_prob(preimage) - transform.log_abs_det_jacobian(preimage, command).sum(-1)
        return command, log_prob

    def acting_actions(self, observation: Tensor, draws: Tensor) -> Tensor:
        return self.sample(self.policy(observation))[0]

    def critic_loss(self, batch: TensorDictBase) -> Tensor:
        nxt = batch["next"]
        with torch.no_grad():
            next_action, log_prob = self.sample(self.policy(nxt["observation"]))
            values = torch.stack(
                [self.value(c, next_action, nxt["observation"], w) for c, w in enumerate(self.target_critics)]
            )
            alpha = self.log_alpha.exp()[:, None]
            target = self.td_target(batch, (values - alpha * log_prob).min(0).values)
        return self.critics_loss(batch, target)

    def losses(self, batch: TensorDictBase) -> Tensor:
        """[P]: the actor's, the critics' and the temperature's losses summed, in SACLoss's order."""
        critics = self.critic_loss(batch).mean(-1)
        observation = batch["observation"]
        command, log_prob = self.sample(self.policy(observation))
        fixed = [[w.detach() for w in critic.parameters()] for critic in self.critics]
        value = torch.stack([self.value(c, command, observation, w) for c, w in enumerate(fixed)]).min(0).values
        actor = (self.log_alpha.detach().exp()[:, None] * log_prob - value).mean(-1)
        temperature = (-self.log_alpha[:, None] * (log_prob.detach() + self.target_entropy)).mean(-1)
        return actor + critics + temperature


class StackedDiscreteSACLearner(StackedSACLearner):
    """DiscreteSACLoss over the stack: a categorical policy over the actions and critics of every action,
    whose expectations are exact sums over the actions (no samples in the update); targets the policy's
    expectation of the smaller target critic less alpha log p; the actor's loss the expectation of alpha
    log p less the smaller (fixed) critic; the temperature's -log alpha (minus the entropy + target).
    Acting samples each member's categorical from its own stream, as torch's ``Categorical.sample``."""

    def log_policy(self, observation: Tensor, weights: Sequence[Tensor] | None = None) -> Tensor:
        """[P, B, actions]: the members' log-probabilities (Categorical's normalised logits)."""
        return torch.log_softmax(self.actor(observation, None, weights), -1)

    def action_values(self, critic: int, observation: Tensor, weights: Sequence[Tensor] | None = None) -> Tensor:
        """[P, B, actions]: a critic's value of every action."""
        return self.critics[critic](observation, None, weights)

    def acting_actions(self, observation: Tensor, draws: Tensor) -> Tensor:
        probs = self.log_policy(observation).exp()
        rows = [
            torch.multinomial(p.reshape(-1, p.shape[-1]), 1, True, generator=s)
            for p, s in zip(probs, self.streams, strict=True)
        ]
        return torch.stack(rows).view(probs.shape[:-1])

    def greedy_actions(self, observation: Tensor, members: Tensor) -> Tensor:
        return self.actor(observation, None, [w.detach()[members] for w in self.actor_params]).argmax(-1)

    def critic_loss(self, batch: TensorDictBase) -> Tensor:
        nxt = batch["next"]
        with torch.no_grad():
            probs = self.log_policy(nxt["observation"]).exp()
            log_prob = torch.log(torch.where(probs == 0, 1e-8, probs))  # DiscreteSACLoss's, on its default path
            values = torch.stack(
                [self.action_values(c, nxt["observation"], w) for c, w in enumerate(self.target_critics)]
            )
            alpha = self.log_alpha.exp()[:, None, None]
            target = self.td_target(batch, (probs * (values.min(0).values - alpha * log_prob)).sum(-1))
        values = torch.stack([self.action_values(c, batch["observation"]) for c in range(len(self.critics))])
        chosen = values.gather(-1, batch["action"].expand(values.shape[:-1])[..., None]).squeeze(-1)
        return distance_loss(chosen, target.expand_as(chosen), self.algo.loss.loss_function).sum(0)

    def losses(self, batch: TensorDictBase) -> Tensor:
        """[P]: the actor's, the critics' and the temperature's losses summed, in DiscreteSACLoss's order."""
        critics = self.critic_loss(batch).mean(-1)
        observation = batch["observation"]
        log_prob = self.log_policy(observation)
        probs = log_prob.exp()
        fixed = [[w.detach() for w in critic.parameters()] for critic in self.critics]
        value = torch.stack([self.action_values(c, observation, w) for c, w in enumerate(fixed)]).min(0).values
        actor = (probs * (self.log_alpha.detach().exp()[:, None, None] * log_prob - value)).sum(-1).mean(-1)
        negative_entropy = (log_prob * probs).sum(-1).detach()
        temperature = (-self.log_alpha[:, None] * (negative_entropy + self.target_entropy)).mean(-1)
        return actor + critics + temperature
