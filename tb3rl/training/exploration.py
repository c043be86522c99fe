"""The authors' multiplicative epsilon schedule on top of torchrl's EGreedyModule."""

from __future__ import annotations

import torch
from torchrl.modules import EGreedyModule


class MultiplicativeEGreedy(EGreedyModule):
    """``eps <- max(eps_end, eps * decay)`` per learning step; torchrl's schedule is only linear.

    Acting is EGreedyModule's own (random actions only under ExplorationType.RANDOM).
    """

    def __init__(self, *args: object, decay: float = 0.99, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)
        self.decay = decay

    def step(self, frames: int = 1) -> None:
        self.eps.data.copy_(torch.maximum(self.eps_end, self.eps * self.decay**frames))
