"""PPO through the population loop: every member's rollout trained on for some epochs, then emptied.

The loop stores each step in the members' buffer (replay_buffer.capacity frames: the rollout) and, once it
is full, hands it over in time order. Each member then does what TorchRL's sota ppo_mujoco does with its
batch: the behaviour policy's log-probabilities (the policy has not moved during the rollout), then for
every epoch GAE with the current critic and a pass over the rollout in minibatches, shuffled by the
member's own generator so that a member does not depend on its mates.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase, stack
from torch import Tensor

from tb3rl.config import ExplorationConfig, NetworkConfig, OptimConfig
from tb3rl.population.loss_learner import LossModuleLearner
from tb3rl.training.factories import LossParts


class PPOLearner(LossModuleLearner):
    """P members' ClipPPOLoss, trained once a rollout is full (``learn_rollout``), never from a replay."""

    on_policy = True

    def __init__(
        self,
        parts: Sequence[LossParts],
        network: NetworkConfig,
        optim: OptimConfig,
        exploration: ExplorationConfig,
        streams: Sequence[torch.Generator],
        epochs: int,
    ) -> None:
        super().__init__(parts, network, optim, exploration, streams)
        self.epochs = epochs

    def learn_rollout(self, rollout: TensorDictBase, minibatch: int) -> tuple[Tensor, int]:
        """``rollout`` [P, E, T] transitions in time order (time last); the last minibatch's [P] losses and
        the number of gradient steps each member took."""
        members = [self._with_behaviour_log_prob(p, rollout[p]) for p in range(len(self.parts))]
        frames = members[0].numel()
        steps = frames // minibatch
        losses = torch.full((len(members),), float("nan"))
        for _ in range(self.epochs):
            shuffled = []
            for p, member in enumerate(members):
                with torch.no_grad():
                    self.parts[p].loss.value_estimator(member)  # advantage and value target, current critic
                order = torch.randperm(frames, generator=self.streams[p], device=self.streams[p].device)
                shuffled.append(member.reshape(-1)[order.to(member.device)])
            for k in range(steps):
                batch = stack([rows[k * minibatch : (k + 1) * minibatch] for rows in shuffled])
                losses = self.update(batch, None)
        return losses, self.epochs * steps

    def _with_behaviour_log_prob(self, p: int, rollout: TensorDictBase) -> TensorDictBase:
        """Member p's rollout [E, T] with the log-probability its policy gave each action when acting."""
        loss = self.parts[p].loss
        rollout = rollout.clone(False)
        with torch.no_grad():
            distribution = loss.actor_network.get_dist(rollout)
            rollout[loss.tensor_keys.sample_log_prob] = distribution.log_prob(rollout["action"])
        return rollout
