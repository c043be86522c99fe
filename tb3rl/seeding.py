"""Independent random streams derived from one run seed (numpy's SeedSequence).

The environment keeps the plain seed; a population member's agent (exploration, dropout, noise,
replay sampling) and each evaluation get their own stream.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

AGENT_STREAM, EVAL_STREAM = 1, 2  # 3 was the single trainer's prioritised sampler


def derived_seed(seed: int, stream: int) -> int:
    return int(np.random.SeedSequence(entropy=int(seed) & 0xFFFFFFFF, spawn_key=(stream,)).generate_state(1)[0])


def generators(seeds: Sequence[int], stream: int, device: torch.device) -> list[torch.Generator]:
    """One generator a seed, all on ``stream``."""
    return [torch.Generator(device=device).manual_seed(derived_seed(s, stream)) for s in seeds]
