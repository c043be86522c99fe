"""What the population loop asks of a learner: act for P members, update them, carry their state.

Two kinds, chosen by ``train.learner``:

- ``stacked`` (:class:`tb3rl.population.stacked.StackedLearner`): the P members' networks as stacked
  weights and one update for all of them: DQN, Double DQN and C51 with every option; SAC, TD3, DDPG
  and discrete SAC's actors and critics likewise (:mod:`tb3rl.population.stacked_actor_critic`);
- ``torchrl`` (:class:`tb3rl.population.loss_learner.LossModuleLearner`): each member its own TorchRL
  actor, loss module and Adam, updated one after another: for algorithms with no stacked update yet,
  and the reference the stacked update is checked against; PPO's (:mod:`tb3rl.population.on_policy`)
  trains on each full rollout instead of on replayed batches.

A new kind of update is a subclass of :class:`Learner`, a name in ``tb3rl.config.LEARNERS`` and a
branch in ``tb3rl.population.trainer.Population._make_learner``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any

import torch
from tensordict import TensorDictBase
from torch import Tensor

from tb3rl.config import ExplorationConfig


class Learner(ABC):
    """P members' value networks, targets, optimisers and epsilon, at equal progress.

    Every random draw of member p (dropout masks, noisy layers' noise) comes from ``streams[p]``, its
    own generator, so a member's numbers do not depend on its mates.
    """

    acting_draws: int = 0  # uniform draws an acting row hands to ``acting_actions`` (stacked dropout masks)
    on_policy: bool = False  # trained on each full rollout (tb3rl.population.on_policy), not from a replay

    def __init__(self, members: int, exploration: ExplorationConfig, device: torch.device) -> None:
        self.exploration = exploration
        self.epsilon = torch.full((members,), float(exploration.eps_init), device=device)
        self.updates = 0
        self.priorities: Tensor | None = None  # the last update's new priorities [P, B]

    @abstractmethod
    def acting_actions(self, observation: Tensor, draws: Tensor) -> Tensor:
        """[P, E] greedy actions of the members in training mode; ``draws`` [P, E, acting_draws] uniform."""

    @abstractmethod
    def greedy_actions(self, observation: Tensor, members: Tensor) -> Tensor:
        """[M, T] actions of the test protocol (evaluation mode) for the members at indices ``members``."""

    def dropout_masks(self, streams: Sequence[torch.Generator], count: int, rows: int) -> Tensor | None:
        """Keep-masks for ``count`` updates of ``rows`` samples that ``update`` takes, or None."""
        return None

    @abstractmethod
    def update(self, batch: TensorDictBase, keep: Tensor | None, weights: Tensor | None = None) -> Tensor:
        """One gradient step of every member on its batch [P, B]; [P] losses. Sets ``priorities``."""

    @abstractmethod
    def copy_targets(self, members: Tensor) -> None:
        """The authors' copy at an episode end, for the members (indices) whose episode ended."""

    @abstractmethod
    def actor_state(self, member: int) -> dict[str, Tensor]:
        """Member ``member``'s greedy actor as one TorchRL actor's state dict: what evaluate loads."""

    @abstractmethod
    def member_state(self, member: int) -> dict[str, Any]:
        """Member ``member``'s part of its checkpoint: ``network``, ``target``, ``optimizer`` and more."""

    @abstractmethod
    def load_members(self, states: Sequence[dict[str, Any]]) -> None:
        """Every member's ``member_state`` back (a resume, or members handed over)."""

    def step_epsilon(self, count: int) -> None:
        """The exploration schedule after ``count`` learning steps: multiplicative (the authors') or linear
        (torchrl's EGreedyModule)."""
        cfg = self.exploration
        if count == 0:
            return
        if cfg.schedule == "multiplicative":
            self.epsilon = torch.clamp(self.epsilon * cfg.decay**count, min=cfg.eps_end)
        else:
            self.epsilon = torch.clamp(
                self.epsilon - count * (cfg.eps_init - cfg.eps_end) / cfg.annealing_steps, min=cfg.eps_end
            )
