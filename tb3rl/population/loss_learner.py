"""``train.learner=torchrl``: each member its own TorchRL actor, loss module, target updater and Adam.

The loop's learner for algorithms with no stacked update yet, and the reference the stacked update
is checked against (tests/test_population.py). Members are updated one after another, so it is P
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

from tb3rl.config import AlgoConfig, ExplorationConfig, NetworkConfig, OptimConfig
from tb3rl.population.learner import Learner
from tb3rl.training import factories


class LossModuleLearner(Learner):
    """P members as P TorchRL ``DQNLoss`` / ``DistributionalDQNLoss`` modules (factories.make_loss)."""

    def __init__(
        self,
        actors: Sequence[torch.nn.Module],
        algos: Sequence[AlgoConfig],
        network: NetworkConfig,
        optim: OptimConfig,
        exploration: ExplorationConfig,
        streams: Sequence[torch.Generator],
    ) -> None:
        """``actors``: each member's TorchRL actor (factories.make_actor), ``algos`` its algorithm
        (members may differ in DQN/DDQN), ``streams`` its generator for dropout and noise."""
        device = next(actors[0].parameters()).device
        super().__init__(len(actors), exploration, device)
        self.actors, self.streams, self.optim_cfg, self.noisy = list(actors), streams, optim, network.noisy
        self.losses, self.updaters, self.optimizers = [], [], []
        for algo, actor in zip(algos, actors, strict=True):
            loss = factories.make_loss(algo, actor)
            self.losses.append(loss)
            self.updaters.append(factories.make_target_updater(algo, loss))
            self.optimizers.append(factories.make_optimizer(optim, loss))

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

    def _actions(self, member: int, observation: Tensor) -> Tensor:
        td = TensorDict({"observation": observation}, batch_size=observation.shape[:-1])
        return self.actors[member](td)["action"]

    def acting_actions(self, observation: Tensor, draws: Tensor) -> Tensor:
        actions = []
        for p in range(len(self.actors)):
            with self._drawing_from(p):
                actions.append(self._actions(p, observation[p]))
        return torch.stack(actions)

    def greedy_actions(self, observation: Tensor, members: Tensor) -> Tensor:
        actions = []
        for row, p in enumerate(members.tolist()):
            actor = self.actors[p]
            actor.eval()  # no dropout, noisy layers' means
            try:
                actions.append(self._actions(p, observation[row]))
            finally:
                actor.train()
        return torch.stack(actions)

    def update(self, batch: TensorDictBase, keep: Tensor | None, weights: Tensor | None = None) -> Tensor:
        losses, priorities = [], []
        for p, (loss, updater, optimizer) in enumerate(zip(self.losses, self.updaters, self.optimizers, strict=True)):
            sample = batch[p]  # a new TensorDict: the loss's td_error goes into it, not into the batch
            if weights is not None:
                sample[loss.tensor_keys.priority_weight] = weights[p]
            with self._drawing_from(p):
                value = loss(sample)["loss"]
                optimizer.zero_grad(set_to_none=True)
                value.backward()
                if self.optim_cfg.max_grad_norm is not None:
                    torch.nn.utils.clip_grad_norm_(loss.parameters(), self.optim_cfg.max_grad_norm)
                optimizer.step()
                updater.step()
                if self.noisy:  # new noise after every update (Fortunato et al. 2018)
                    self.actors[p].apply(reset_noise)
            losses.append(value.detach())
            priorities.append(sample[loss.tensor_keys.priority].detach().flatten())
        self.updates += 1
        self.priorities = torch.stack(priorities)
        return torch.stack(losses)

    def copy_targets(self, members: Tensor) -> None:
        for p in members.tolist():
            factories.copy_target(self.losses[p])

    def actor_state(self, member: int) -> dict[str, Tensor]:
        return self.actors[member].state_dict()

    def member_state(self, member: int) -> dict[str, Any]:
        return {
            "network": self.losses[member].state_dict(),  # online and target parameters, noise buffers
            "target": {"counter": getattr(self.updaters[member], "counter", None)},  # HardUpdate's
            "optimizer": self.optimizers[member].state_dict(),
            "epsilon": self.epsilon[member].clone(),
            "updates": self.updates,
        }

    def load_members(self, states: Sequence[dict[str, Any]]) -> None:
        for p, state in enumerate(states):
            self.losses[p].load_state_dict(state["network"])
            self.optimizers[p].load_state_dict(state["optimizer"])
            counter = state["target"]["counter"]
            if counter is not None:
                self.updaters[p].counter = _checked_counter(counter, self.updaters[p])
        self.epsilon = torch.stack([s["epsilon"] for s in states]).to(self.epsilon.device)
        self.updates = states[0]["updates"]


def _checked_counter(counter: object, updater: object) -> int:
    """A HardUpdate's saved step counter, refused unless it is one the updater can reach (a bad one would
    silently stop its target copies)."""
    period = updater.value_network_update_interval
    if isinstance(counter, bool) or not isinstance(counter, int) or not 0 <= counter <= period:
        raise ValueError(f"target counter is not a whole number in [0, {period}]")
    return counter
