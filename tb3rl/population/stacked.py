"""P independent Q-networks as stacked weights, and their DQN / Double DQN / C51 update.

TorchRL's ``DQNLoss`` holds one ``double_dqn`` flag and one target copy for its whole value
network, and its hard/soft updaters copy everything at once; a population needs each per member
(the authors copy a member's target at that member's episode ends), so the update is written here
with TorchRL's TD(0) estimator (n-step transitions: with their gamma^m bootstrap) and distance
loss, and C51's as TorchRL's ``DistributionalDQNLoss`` computes it. Adam is elementwise, so one
(fused) Adam over the stacked tensors is P independent optimisers; gradient clipping is done per member.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDictBase
from torch import Tensor, nn
from torchrl.modules import NoisyLinear
from torchrl.modules.models import DuelingMlpDQNet
from torchrl.objectives.utils import distance_loss
from torchrl.objectives.value.functional import td0_return_estimate

from tb3rl.config import AlgoConfig, ExplorationConfig, OptimConfig
from tb3rl.population.learner import Learner
from tb3rl.training.factories import make_optimizer
from tb3rl.training.nstep import STEPS_KEY


class StackedQNetwork(nn.Module):
    """Members' MLPs (factories.make_q_network layout, plain or dueling head) as [P, in + 1, out]
    weights: one batched matmul a layer.

    So that a member's numbers do not depend on how many mates it has or where it sits:
    * the bias is the weight matrix's row ``in``, multiplied by a column of ones, so its gradient is a
      batched matmul too (a broadcast bias's gradient is a reduction whose order changes with P);
    * each member's matrix is padded with zero rows to a multiple of ``ALIGN`` numbers, so that the
      optimiser's vectorised loops never reach one member's numbers in their scalar tail (which rounds
      differently); the padding has zero gradient and stays zero.
    ``forward(x [P, B, in], keep [P, B, H] or None)``: ``keep`` is the dropout mask before the output
    layer, drawn by the caller from each member's own generator.

    Noisy layers (TorchRL's ``NoisyLinear``) stack as means ``weights``, deviations ``sigmas`` and
    factorised noise buffers ``noise`` in the same layout (the bias row's noise is the outputs' noise),
    and multiply by ``mu + sigma * noise``; each member redraws its noise from its own generator
    (``resample_noise``), and an explicit ``weights`` argument (the test protocol's means) bypasses it.
    """

    ALIGN = 64  # numbers: a multiple of every CPU vector width and unroll torch's kernels use

    def __init__(
        self, networks: Sequence[nn.Module], activation: type[nn.Module], dropout: float, head: str = "q"
    ) -> None:
        super().__init__()
        layers = [self._linears(net, head) for net in networks]
        self.layer_parts = layers[0]  # member 0's layers: their sizes, for resample_noise
        self.in_rows = [layer[0].in_features + 1 for layer in layers[0]]
        self.noisy = isinstance(layers[0][0][0], NoisyLinear)

        def stacked(part: str) -> list[Tensor]:
            return [
                torch.stack([self._padded(*self._weight_and_bias(m[i], part)) for m in layers])
                for i in range(len(layers[0]))
            ]

        self.weights = nn.ParameterList(nn.Parameter(w) for w in stacked("mu" if self.noisy else ""))
        if self.noisy:
            self.sigmas = nn.ParameterList(nn.Parameter(w) for w in stacked("sigma"))
            for i, noise in enumerate(stacked("epsilon")):
                self.register_buffer(f"noise_{i}", noise)
        self.activation = activation()
        self.dropout = dropout
        self.head = head
        self._noisy_weights: list[Tensor] | None = None  # mu + sigma * noise: several forwards share one build

    @staticmethod
    def _linears(network: nn.Module, head: str) -> list:
        """``network``'s (or the one inside an actor's) hidden layers, then its output layer(s): the
        dueling head's advantage and value side by side in one matrix (columns: the actions'
        advantages, then the value), so that it is one matmul too."""
        if head == "dueling":
            dueling = next(m for m in network.modules() if isinstance(m, DuelingMlpDQNet))
            hidden = [m for m in dueling.features.modules() if isinstance(m, nn.Linear)]
            return [*((m,) for m in hidden), (dueling.advantage[0], dueling.value[0])]
        return [(m,) for m in network.modules() if isinstance(m, nn.Linear)]  # NoisyLinear is one too

    @staticmethod
    def _weight_and_bias(parts: tuple[nn.Linear, ...], part: str) -> tuple[Tensor, Tensor]:
        """The layer's weight (transposed) and bias: ``part`` "" for nn.Linear, "mu", "sigma" or
        "epsilon" for NoisyLinear's ``weight_<part>`` and ``bias_<part>``."""
        suffix = f"_{part}" if part else ""
        weight = torch.cat([getattr(linear, "weight" + suffix).detach().T for linear in parts], -1)
        return weight, torch.cat([getattr(linear, "bias" + suffix).detach() for linear in parts], -1)

    @classmethod
    def _padded(cls, weight: Tensor, bias: Tensor) -> Tensor:
        rows, columns = weight.shape[0] + 1, weight.shape[1]
        step = cls.ALIGN // math.gcd(columns, cls.ALIGN)  # rows per aligned block
        padded = weight.new_zeros((-(-rows // step) * step, columns))
        padded[: rows - 1], padded[rows - 1] = weight, bias
        return padded

    @property
    def members(self) -> int:
        return self.weights[0].shape[0]

    @property
    def last_hidden(self) -> int:
        return self.in_rows[-1] - 1

    @property
    def noise(self) -> list[Tensor]:
        return [getattr(self, f"noise_{i}") for i in range(len(self.in_rows))] if self.noisy else []

    def layer_weights(
        self, params: Sequence[Tensor] | None = None, noise: Sequence[Tensor] | None = None
    ) -> Sequence[Tensor]:
        """What each layer multiplies by: the weights, or ``mu + sigma * noise`` for noisy layers.
        ``params`` (in ``parameters()`` order) and ``noise`` replace the network's own (a target copy)."""
        if not self.noisy:  # the hot path: no list built
            return self.weights if params is None else params
        if params is None and noise is None:
            if self._noisy_weights is None:
                with torch.enable_grad():  # built while acting too, it must still carry the update's gradient
                    self._noisy_weights = self.combine(list(self.parameters()), self.noise)
            return self._noisy_weights
        params = list(self.parameters()) if params is None else list(params)
        return self.combine(params, self.noise if noise is None else noise)

    def combine(self, params: Sequence[Tensor], noise: Sequence[Tensor]) -> list[Tensor]:
        """Noisy layers' ``mu + sigma * noise`` from ``params`` (means, then deviations) and ``noise``."""
        count = len(self.in_rows)
        return [mu + sigma * eps for mu, sigma, eps in zip(params[:count], params[count:], noise, strict=True)]

    def weights_changed(self) -> None:
        """Forget the built noisy weights: call after the means, deviations or noise change in place
        (an optimiser step, a new noise draw, a loaded checkpoint)."""
        self._noisy_weights = None

    @torch.no_grad()
    def resample_noise(self, streams: Sequence[torch.Generator]) -> None:
        """New factorised Gaussian noise, each member from its own stream, as NoisyLinear.reset_noise
        draws it: f(x) = sign(x) sqrt(|x|) of standard normals for the inputs and for the outputs of
        each layer (a dueling head's advantage and value layers each their own)."""
        sizes = [(linear.in_features, linear.out_features) for layer in self.layer_parts for linear in layer]
        draws = torch.stack([torch.randn(sum(i + o for i, o in sizes), generator=g, device=g.device) for g in streams])
        scaled, offset = draws.sign() * draws.abs().sqrt(), 0
        ones = scaled.new_ones((scaled.shape[0], 1))
        for layer, noise, rows in zip(self.layer_parts, self.noise, self.in_rows, strict=True):
            column = 0
            for linear in layer:
                inputs = torch.cat((scaled[:, offset : offset + linear.in_features], ones), -1)  # the bias row: 1
                offset += linear.in_features
                outputs = scaled[:, offset : offset + linear.out_features]
                offset += linear.out_features
                block = noise[:, :rows, column : column + linear.out_features]
                torch.mul(inputs[:, :, None], outputs[:, None, :], out=block)  # in place: one pass, not two
                column += linear.out_features
        self.weights_changed()

    def forward(self, x: Tensor, keep: Tensor | None = None, weights: Sequence[Tensor] | None = None) -> Tensor:
        """Q-values [P, B, actions]; ``weights`` replaces what the layers multiply by (a target copy, a
        subset of members, the noisy layers' means)."""
        weights = [
            w[:, :rows]
            for w, rows in zip(self.layer_weights() if weights is None else weights, self.in_rows, strict=True)
        ]
        single = weights[0].shape[0] == 1
        if single:
            # a batch of one takes another matmul path with other rounding; padded with a frozen copy of
            # itself it is summed as in any larger population (adding the copy's zero gradient is exact)
            weights = [torch.cat((w, w.detach())) for w in weights]
            x, keep = torch.cat((x, x)), None if keep is None else torch.cat((keep, keep))
        last = len(weights) - 1
        ones = x.new_ones((*x.shape[:-1], 1))
        for i, weight in enumerate(weights):
            if i == last and keep is not None and self.dropout > 0:
                x = x * keep / (1 - self.dropout)
            x = torch.bmm(torch.cat((x, ones), -1), weight)
            if i < last:
                x = self.activation(x)
        if self.head == "dueling":  # as torchrl's DuelingMlpDQNet: value + advantage - mean advantage
            advantage, value = x[..., :-1], x[..., -1:]
            x = value + advantage - advantage.mean(dim=-1, keepdim=True)
        return x[:1] if single else x

    def member_state(self, member: int, template: nn.Module) -> dict[str, Tensor]:
        """Member ``member``'s weights (noisy: means, deviations and noise) as ``template``'s state dict
        (a single network of the same layout)."""
        parts = [("_mu", self.weights), ("_sigma", self.sigmas), ("_epsilon", self.noise)] if self.noisy else []
        with torch.no_grad():
            for suffix, stacked in parts or [("", self.weights)]:
                layers = zip(self._linears(template, self.head), stacked, self.in_rows, strict=True)
                for layer, weight, rows in layers:
                    column = 0
                    for linear in layer:
                        columns = slice(column, column + linear.out_features)
                        getattr(linear, "weight" + suffix).copy_(weight[member, : rows - 1, columns].T)
                        getattr(linear, "bias" + suffix).copy_(weight[member, rows - 1, columns])
                        column += linear.out_features
        return {k: v.detach().clone() for k, v in template.state_dict().items()}


def _squared_norms(stacked: Tensor) -> Tensor:
    """[P] squared norms as batched dot products (bmm): a plain sum's order would change with P."""
    rows = stacked.reshape(stacked.shape[0], -1)  # [P] too (SAC's temperatures)
    if rows.shape[0] == 1:  # batch one takes another path (see StackedQNetwork.forward)
        rows = torch.cat((rows, rows))
    return torch.bmm(rows[:, None], rows[:, :, None]).view(-1)[: stacked.shape[0]]


def clip_per_member(grads: Sequence[Tensor], max_norm: float) -> None:
    """torch.nn.utils.clip_grad_norm_ per member of stacked gradients: each member's own total norm and
    coefficient."""
    norms = torch.stack([_squared_norms(g) for g in grads]).sum(0).sqrt()
    coefficient = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(_per_member(g, coefficient))


def adam_member_state(optimizer: torch.optim.Adam, params: Sequence[Tensor], member: int) -> dict[str, list]:
    """Member ``member``'s rows of a stacked Adam's moments, and each parameter's step count (shared by all
    members); None where a parameter has had no step yet."""
    adam = [optimizer.state.get(param, {}) for param in params]
    return {
        "step": [float(s["step"]) if s else 0.0 for s in adam],
        "exp_avg": [s["exp_avg"][member].clone() if s else None for s in adam],
        "exp_avg_sq": [s["exp_avg_sq"][member].clone() if s else None for s in adam],
    }


def load_adam_members(optimizer: torch.optim.Adam, states: Sequence[dict[str, list]]) -> None:
    """Every member's ``adam_member_state`` back into the stacked Adam, in member order."""
    saved, first = optimizer.state_dict(), states[0]
    saved["state"] = {
        i: {
            "step": torch.tensor(first["step"][i]),
            "exp_avg": torch.stack([s["exp_avg"][i] for s in states]),
            "exp_avg_sq": torch.stack([s["exp_avg_sq"][i] for s in states]),
        }
        for i in range(len(first["exp_avg"]))
        if first["exp_avg"][i] is not None
    }
    optimizer.load_state_dict(saved)


def _per_member(tensor: Tensor, values: Tensor) -> Tensor:
    """``values`` [P] shaped to broadcast over a stacked tensor [P, ...]."""
    return values.view(-1, *([1] * (tensor.dim() - 1)))


class StackedLearner(Learner):
    """Online and target weights, Adam, epsilon and the update rule of P members at equal progress.

    Noisy layers as TorchRL has them (train.learner=torchrl): every member draws new noise from
    its ``noise_streams`` generator after every update (Fortunato et al. 2018); the target keeps the
    noise it was built with, because TorchRL's Hard/SoftUpdate move parameters only (not buffers),
    until the authors' episode-end copy, which copies the noise with the weights (factories.copy_target).
    Its ``priorities`` are the squared TD errors, or C51's per-sample losses."""

    def __init__(
        self,
        network: StackedQNetwork,
        double_dqn: Tensor,
        algo: AlgoConfig,
        optim: OptimConfig,
        exploration: ExplorationConfig,
        noise_streams: Sequence[torch.Generator] = (),
        support: Tensor | None = None,
        template: nn.Module | None = None,
    ) -> None:
        """``support``: C51's atoms (algo.support, as factories.make_actor lays them), None for Q-values;
        ``template``: one member's TorchRL actor, the layout ``actor_state`` writes."""
        super().__init__(network.members, exploration, network.weights[0].device)
        if network.noisy and len(noise_streams) != network.members:
            raise ValueError(f"noisy layers need one noise generator a member ({network.members})")
        self.network, self.noise_streams, self.support = network, noise_streams, support
        if support is not None:  # read once: a device tensor's values sync the host
            self.v_min, self.v_max = float(support[0]), float(support[-1])
        self.double_dqn = double_dqn  # [P] bool
        self.any_double = bool(double_dqn.any())  # read once: a device tensor's truth value syncs the host
        self.double = double_dqn.tolist()  # the dropout masks' per-member count, read once
        self.algo, self.optim_cfg, self.template = algo, optim, template
        self.acting_draws = network.last_hidden if network.dropout > 0 else 0
        self.params = list(network.parameters())
        self.target = [p.detach().clone() for p in self.params]
        self.target_noise = [n.clone() for n in network.noise]
        self._target_weights: Sequence[Tensor] | None = None  # built once per target change (noisy layers)
        self.optimizer = make_optimizer(optim, self.params)

    # ------------------------------------------------------------------ acting

    def acting_actions(self, observation: Tensor, draws: Tensor) -> Tensor:
        keep = draws >= self.network.dropout if self.acting_draws else None
        return self.action_values(observation, keep).argmax(-1)

    def greedy_actions(self, observation: Tensor, members: Tensor) -> Tensor:
        weights = [w.detach()[members] for w in self.network.weights]
        return self.action_values(observation, None, weights).argmax(-1)

    def q_values(self, observation: Tensor, keep: Tensor | None) -> Tensor:
        return self.network(observation, keep)

    def target_q_values(self, observation: Tensor, keep: Tensor | None) -> Tensor:
        if self._target_weights is None:
            self._target_weights = self.network.layer_weights(self.target, self.target_noise)
        return self.network(observation, keep, self._target_weights)

    def weights_changed(self) -> None:
        """Forget the built online and target weights: call after changing either in place."""
        self._target_weights = None
        self.network.weights_changed()

    def log_probabilities(self, outputs: Tensor) -> Tensor:
        """C51's log p [P, B, atoms, actions] from the network's outputs, as the C51 network unflattens
        them and TorchRL's DistributionalQValueActor normalises them over the atoms."""
        return outputs.unflatten(-1, (self.support.numel(), -1)).log_softmax(-2)

    def expected(self, log_probabilities: Tensor) -> Tensor:
        """[..., actions] expected returns over the support (DistributionalQValueModule's)."""
        return (log_probabilities.exp() * self.support[:, None]).sum(-2)

    def action_values(
        self, observation: Tensor, keep: Tensor | None = None, weights: Sequence[Tensor] | None = None
    ) -> Tensor:
        """[P, B, actions] values to act on: the Q-values, or C51's expected returns."""
        outputs = self.network(observation, keep, weights)
        return outputs if self.support is None else self.expected(self.log_probabilities(outputs))

    # ------------------------------------------------------------------ learning

    def dropout_masks(self, streams: Sequence[torch.Generator], count: int, rows: int) -> Tensor | None:
        """[forwards, P, count, rows, H] keep-masks: two forwards a DQN update, three a DDQN one.

        Each member draws only its own masks, in one call (so its stream does not depend on its mates'
        algorithms), into its row of one buffer; a DQN member's third block beside DDQN mates keeps
        every unit (its result is not used).
        """
        network = self.network
        if network.dropout <= 0:
            return None
        members, hidden = network.members, network.last_hidden
        forwards = 3 if self.any_double else 2
        block = count * rows * hidden
        draws = torch.ones((members, forwards * block), device=self.params[0].device)
        for row, stream, double in zip(draws, streams, self.double, strict=True):
            row[: (3 if double else 2) * block].uniform_(generator=stream)
        keep = draws.view(members, forwards, count, rows, hidden) >= network.dropout
        return keep.transpose(0, 1)

    def td_loss(self, batch: TensorDictBase, keep: Tensor | None, weights: Tensor | None = None) -> Tensor:
        """[P]: each member's mean TD loss over its batch; with prioritised replay's importance ``weights``
        [P, B], TorchRL's weighted mean sum(w l) / sum(w). Sets ``priorities``: the squared TD errors
        [P, B] (what TorchRL's DQNLoss writes as the new priorities)."""
        if self.support is not None:
            return self.distributional_loss(batch, keep, weights)
        drop = (lambda k: None) if keep is None else (lambda k: keep[k])
        action = batch["action"].long()
        q = self.q_values(batch["observation"], drop(0)).gather(-1, action[..., None])
        nxt = batch["next"]
        with torch.no_grad():
            target_q = self.target_q_values(nxt["observation"], drop(1))
            value = target_q.max(-1, keepdim=True).values
            if self.any_double:
                chosen = self.q_values(nxt["observation"], drop(2)).argmax(-1, keepdim=True)
                double = _per_member(value, self.double_dqn)
                value = torch.where(double, target_q.gather(-1, chosen), value)
            gamma = self.algo.gamma
            if self.algo.n_step > 1:  # n-step transitions bootstrap with gamma^m (tb3rl.training.nstep)
                gamma = gamma ** batch[STEPS_KEY]
            target = td0_return_estimate(gamma, value, nxt["reward"], nxt["terminated"])
        self.priorities = (q - target).detach().pow(2).flatten(1)
        loss = distance_loss(q, target, self.algo.loss.loss_function).flatten(1)
        return loss.mean(1) if weights is None else (loss * weights).sum(1) / weights.sum(1)

    def distributional_loss(self, batch: TensorDictBase, keep: Tensor | None, weights: Tensor | None) -> Tensor:
        """[P]: TorchRL's DistributionalDQNLoss for each member: the cross-entropy between the taken
        action's distribution and the target network's distribution of the online network's greedy next
        action (so double, as TorchRL's), its return shifted and projected onto the support. Sets
        ``priorities``: that cross-entropy per sample (what TorchRL writes as the new priorities)."""
        drop = (lambda k: None) if keep is None else (lambda k: keep[k])
        atoms, v_min, v_max = self.support.numel(), self.v_min, self.v_max
        action = batch["action"].long()[..., None, None].expand(*batch.batch_size, atoms, 1)
        log_p = self.log_probabilities(self.q_values(batch["observation"], drop(0))).gather(-1, action).squeeze(-1)
        nxt = batch["next"]
        with torch.no_grad():
            greedy = self.expected(self.log_probabilities(self.q_values(nxt["observation"], drop(2)))).argmax(-1)
            target = self.log_probabilities(self.target_q_values(nxt["observation"], drop(1))).exp()
            greedy = greedy[..., None, None].expand(*batch.batch_size, atoms, 1)
            next_p = target.gather(-1, greedy).squeeze(-1)  # [P, B, atoms]
            gamma = self.algo.gamma ** batch[STEPS_KEY] if self.algo.n_step > 1 else self.algo.gamma
            reward = nxt["reward"]
            shifted = reward + (1 - nxt["terminated"].to(reward.dtype)) * gamma * self.support
            b = (shifted.clamp(min=v_min, max=v_max) - v_min) / ((v_max - v_min) / (atoms - 1))
            low, up = b.floor().long(), b.ceil().long()
            low[(up > 0) & (low == up)] -= 1  # no mass lost where b is a whole atom (TorchRL's fix)
            up[(low < atoms - 1) & (low == up)] += 1
            projected = torch.zeros_like(next_p)
            projected.scatter_add_(-1, low, next_p * (up.to(b.dtype) - b))
            projected.scatter_add_(-1, up, next_p * (b - low.to(b.dtype)))
        loss = -(projected * log_p).sum(-1)  # [P, B]
        self.priorities = loss.detach()
        return loss.mean(1) if weights is None else (loss * weights).sum(1) / weights.sum(1)

    def update(self, batch: TensorDictBase, keep: Tensor | None, weights: Tensor | None = None) -> Tensor:
        """One gradient step of every member; [P] losses. The sum's gradient for member p is its own loss's."""
        loss = self.td_loss(batch, keep, weights)
        self.optimizer.zero_grad(set_to_none=True)
        loss.sum().backward()
        if self.optim_cfg.max_grad_norm is not None:
            clip_per_member([p.grad for p in self.params if p.grad is not None], self.optim_cfg.max_grad_norm)
        self.optimizer.step()
        self.network.weights_changed()
        self.updates += 1
        self._follow_target()
        if self.network.noisy:
            self.network.resample_noise(self.noise_streams)
        return loss.detach()

    def _follow_target(self) -> None:
        target = self.algo.target_update
        with torch.no_grad():
            if target.kind == "soft":
                torch._foreach_lerp_(self.target, self.params, target.tau)
                self._target_weights = None
            elif self.updates % target.period == 0:  # torchrl HardUpdate: every period-th step
                torch._foreach_copy_(self.target, self.params)
                self._target_weights = None

    def copy_targets(self, members: Tensor) -> None:
        """The authors' copy at an episode end, for the members (indices) whose episode ended."""
        if members.numel() == 0:
            return
        with torch.no_grad():
            targets, sources = [*self.target, *self.target_noise], [*self.params, *self.network.noise]
            for target, online in zip(targets, sources, strict=True):
                target.index_copy_(0, members, online.index_select(0, members))
        self._target_weights = None

    # ------------------------------------------------------------------ state

    def actor_state(self, member: int) -> dict[str, Tensor]:
        assert self.template is not None, "a learner built without a template actor"
        return self.network.member_state(member, self.template)

    def member_state(self, member: int) -> dict[str, Any]:
        return {
            "network": [param.detach()[member].clone() for param in self.params],
            "target": [target[member].clone() for target in self.target],
            "noise": [noise[member].clone() for noise in self.network.noise],  # noisy layers' draws
            "target_noise": [noise[member].clone() for noise in self.target_noise],
            "optimizer": adam_member_state(self.optimizer, self.params, member),
            "epsilon": self.epsilon[member].clone(),
            "updates": self.updates,
        }

    def load_members(self, states: Sequence[dict[str, Any]]) -> None:
        with torch.no_grad():
            for i, (param, target) in enumerate(zip(self.params, self.target, strict=True)):
                param.copy_(torch.stack([s["network"][i] for s in states]))
                target.copy_(torch.stack([s["target"][i] for s in states]))
            for key, buffers in (("noise", self.network.noise), ("target_noise", self.target_noise)):
                for i, buffer in enumerate(buffers):
                    buffer.copy_(torch.stack([s[key][i] for s in states]))
        self.weights_changed()
        load_adam_members(self.optimizer, [s["optimizer"] for s in states])
        self.epsilon = torch.stack([s["epsilon"] for s in states]).to(self.epsilon.device)
        self.updates = states[0]["updates"]
