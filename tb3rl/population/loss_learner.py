"""``train.learner=torchrl``: each member its own TorchRL actor, loss module, target updater and Adam.

The loop's learner for algorithms with no stacked update yet (PPO, through tb3rl.population.on_policy),
and the reference the stacked updates are checked against
(tests/test_population.py, tests/test_stacked_actor_critic.py). Members are updated one after another, so it is P
times one member's cost. TorchRL's dropout and noisy layers draw from torch's global generator: for
member p's turn that generator holds member p's own stream (``_drawing_from``), so a member's numbers
do not depend on its mates.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torch import Tensor
from torchrl.modules import reset_noise

from tb3rl.config import ExplorationConfig, NetworkConfig, OptimConfig
from tb3rl.population.learner import Learner
from tb3rl.training import factories
from tb3rl.training.factories import LossParts


class LossModuleLearner(Learner):
    """P members as P TorchRL loss modules: DQN's and C51's (factories.make_q_parts), SAC's, TD3's and
    DDPG's (tb3rl.training.actor_critic.make_parts)."""

    def __init__(
        self,
        parts: Sequence[LossParts],
        network: NetworkConfig,
        optim: OptimConfig,
        exploration: ExplorationConfig,
        streams: Sequence[torch.Generator],
    ) -> None:
        """``parts``: each member's modules (members may differ in DQN/DDQN), ``streams`` its generator for
        dropout, noise and SAC's samples."""
        device = next(parts[0].greedy.parameters()).device
        super().__init__(len(parts), exploration, device)
        self.parts, self.streams, self.optim_cfg, self.noisy = list(parts), streams, optim, network.noisy

    @contextmanager
    def _drawing_from(self, member: int) -> Iterator[None]:
        """Torch's global generator holds member ``member``'s stream while inside; restored after."""
        stream = self.streams[member]
        devices = [stream.device.index or 0] if stream.device.type == "cuda" else []
        with torch.random.fork_rng(devices=devices):
            default = torch.cuda.default_generators[devices[0]] if devices else torch.default_generator
            default.set_state(stream.get_state())
            yield
            stream.set_state(default.get_state())

    @staticmethod
    def _actions(actor: torch.nn.Module, observation: Tensor) -> Tensor:
        td = TensorDict({"observation": observation}, batch_size=observation.shape[:-1])
        return actor(td)["action"]

    def acting_actions(self, observation: Tensor, draws: Tensor) -> Tensor:
        actions = []
        for p, parts in enumerate(self.parts):
            with self._drawing_from(p):
                actions.append(self._actions(parts.acting, observation[p]))
        return torch.stack(actions)

    def greedy_actions(self, observation: Tensor, members: Tensor) -> Tensor:
        actions = []
        for row, p in enumerate(members.tolist()):
            actor = self.parts[p].greedy
            actor.eval()  # no dropout, noisy layers' means
            try:
                actions.append(self._actions(actor, observation[row]))
            finally:
                actor.train()
        return torch.stack(actions)

    def update(self, batch: TensorDictBase, keep: Tensor | None, weights: Tensor | None = None) -> Tensor:
        losses, priorities = [], []
        for p, parts in enumerate(self.parts):
            sample = batch[p]  # a new TensorDict: the loss's td_error goes into it, not into the batch
            if weights is not None:
                sample[parts.loss.tensor_keys.priority_weight] = weights[p]
            with self._drawing_from(p):
                losses.append(self._step(parts, sample).detach())
                if self.noisy:  # new noise after every update (Fortunato et al. 2018)
                    parts.acting.apply(reset_noise)
            priority_key = getattr(parts.loss.tensor_keys, "priority", None)  # PPO's keys have none
            priority = None if priority_key is None else sample.get(priority_key, None)
            priorities.append(None if priority is None else priority.detach().flatten())
        self.updates += 1
        self.priorities = None if None in priorities else torch.stack(priorities)
        return torch.stack(losses)

    def _step(self, parts: LossParts, sample: TensorDictBase) -> Tensor:
        """One member's gradient step: the sum of its loss terms (DQN's one; an actor-critic's actor, critic
        and temperature), or TD3's critics alone between its actor's steps; then its targets follow."""
        loss = parts.loss
        moves_actor = self.updates % parts.actor_every == 0
        if moves_actor:
            terms = loss(sample)
            value = sum(value for key, value in terms.items() if key.startswith("loss"))
        else:
            value = loss.value_loss(sample)[0]
        parts.optimizer.zero_grad(set_to_none=True)  # an actor without a gradient is not stepped
        value.backward()
        if self.optim_cfg.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(loss.parameters(), self.optim_cfg.max_grad_norm)
        parts.optimizer.step()
        if moves_actor and parts.updater is not None:
            parts.updater.step()
        return value

    def copy_targets(self, members: Tensor) -> None:
        for p in members.tolist():
            factories.copy_target(self.parts[p].loss)

    def actor_state(self, member: int) -> dict[str, Tensor]:
        return self.parts[member].greedy.state_dict()

    def member_state(self, member: int) -> dict[str, Any]:
        parts = self.parts[member]
        return {
            "network": parts.loss.state_dict(),  # online and target parameters, noise buffers, SAC's alpha
            "target": {"counter": getattr(parts.updater, "counter", None)},  # HardUpdate's
            "optimizer": parts.optimizer.state_dict(),
            "epsilon": self.epsilon[member].clone(),
            "updates": self.updates,
        }

    def load_members(self, states: Sequence[dict[str, Any]]) -> None:
        for parts, state in zip(self.parts, states, strict=True):
            parts.loss.load_state_dict(state["network"])
            parts.optimizer.load_state_dict(state["optimizer"])
            counter = state["target"]["counter"]
            if counter is not None:
                parts.updater.counter = _checked_counter(counter, parts.updater)
        self.epsilon = torch.stack([s["epsilon"] for s in states]).to(self.epsilon.device)
        self.updates = states[0]["updates"]


def _checked_counter(counter: object, updater: object) -> int:
    """A HardUpdate's saved step counter, refused unless it is one the updater can reach (a bad one would
    silently stop its target copies)."""
    period = updater.value_network_update_interval
    if isinstance(counter, bool) or not isinstance(counter, int) or not 0 <= counter <= period:
        raise ValueError(f"target counter is not a whole number in [0, {period}]")
    return counter
