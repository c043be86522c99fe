"""The logged reward and length of episodes that a resume cuts in two.

TorchRL's ``RewardSum`` and ``StepCounter`` restart at zero on the collector's first reset, also for
the episodes a resumed run continues (``NavEnv.resume_in_flight``); a checkpoint taken while some
environments are mid-episode (every population checkpoint: one member's episode end) keeps what
those episodes had, and their first end after the resume adds it back, so episode_reward.csv and
episode_length.csv equal an uninterrupted run's.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torch import Tensor

KEYS = ("episode_reward", "step_count")  # RewardSum's and StepCounter's entries


class EpisodeStatsAcrossResume:
    """Completes the ``next`` entries [N] of each step; remembers the latest for the checkpoint."""

    def __init__(self) -> None:
        self.carried: dict[str, Tensor] | None = None  # [N, 1] per key: the in-flight episodes' share before
        self._latest: TensorDictBase | None = None

    def complete(self, following: TensorDictBase) -> TensorDictBase:
        """``following``: a step's ``next`` entries (batch [N], or [P, E] with N = P * E rows in that
        order); with the pre-resume part added where it is missing."""
        if self.carried is not None:
            following = following.clone(recurse=False)  # new entries for the two keys only
            shape = following["done"].shape
            for key in KEYS:
                following.set(key, following[key] + self.carried[key].reshape(shape).to(following[key].dtype))
            done = following["done"].reshape(-1, 1)
            self.carried = {k: torch.where(done, torch.zeros_like(v), v) for k, v in self.carried.items()}
            if not any(bool(v.any()) for v in self.carried.values()):
                self.carried = None  # every cut episode has ended
        self._latest = following
        return following

    def in_flight(self, rows: slice) -> dict[str, Tensor] | None:
        """The episodes in flight after the latest step, rows ``rows`` (zero where one just ended)."""
        if self._latest is None:
            return None
        latest = self._latest.reshape(-1)  # at checkpoints only: the rows in N order
        done = latest["done"][rows]
        return {k: torch.where(done, torch.zeros_like(latest[k][rows]), latest[k][rows]).cpu() for k in KEYS}

    def load(self, shares: list[dict[str, Tensor] | None], device: torch.device) -> None:
        """The members' shares side by side (a checkpoint without them: episodes counted from the resume)."""
        if any(share is None for share in shares):
            return
        self.carried = {k: torch.cat([share[k] for share in shares]).to(device) for k in KEYS}
