"""Will a population's replay fit? Its members' rings dominate its memory (1M rows each by default).

TorchRL's ``LazyTensorStorage`` reserves the whole ring at the first write and the rows fill as
training goes, so a population too large for the machine fails hours in, killed by the kernel.
Checked up front instead: the launcher sizes populations to fit, a population that cannot is a
one-line error.
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from omegaconf import DictConfig

from tb3rl.envs.config import env_config_from
from tb3rl.errors import ConfigError
from tb3rl.training.lifecycle import scaled_budget

GIB = 2**30
USABLE_SHARE = 0.8  # of the memory available at start: the rest for the networks, environments and checkpoints


def replay_rows(cfg: DictConfig) -> int:
    """Rows a member's ring will hold: its capacity, or fewer when the budget ends first (an episode
    lasts at most ``env.max_steps`` frames; the episodes in flight at the end add one per environment)."""
    episodes, frames = scaled_budget(cfg)
    bound = math.inf if frames is None else frames
    if episodes is not None:
        bound = min(bound, (episodes + cfg.train.num_envs) * cfg.env.max_steps)
    return int(min(cfg.replay_buffer.capacity, bound))


def replay_bytes_per_member(cfg: DictConfig) -> int:
    """A member's replay: observation, next observation, action, reward, done, terminated per row, and
    an n-step transition's length (tb3rl.population.replay stores them as one flat row of the
    observation's float type); prioritised replay adds TorchRL's sum and min trees, two float32
    numbers a leaf of ``replay_buffer.capacity`` each."""
    itemsize = 8 if cfg.env.sim_dtype == "float64" else 4
    width = 2 * env_config_from(cfg).history.size + 4 + (cfg.algo.n_step > 1)
    trees = 2 * 2 * 4 * cfg.replay_buffer.capacity if cfg.replay_buffer.prioritized else 0
    return replay_rows(cfg) * width * itemsize + trees


def size_text(count: int) -> str:
    return f"{count / GIB:.1f} GiB" if count >= GIB else f"{count / 2**20:.1f} MiB"


def available_memory(device: torch.device) -> int | None:
    """Bytes free for a new allocation: the GPU's free memory, or Linux's MemAvailable; None if unknown."""
    if device.type == "cuda":
        return int(torch.cuda.mem_get_info(device)[0])
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def members_that_fit(cfg: DictConfig, device: torch.device, side_by_side: int = 1) -> int | None:
    """How many members one of ``side_by_side`` populations may hold; None when memory is unknown."""
    available = available_memory(device)
    if available is None:
        return None
    return int(available * USABLE_SHARE / side_by_side // max(replay_bytes_per_member(cfg), 1))


def check_population_fits(cfg: DictConfig, members: int, device: torch.device) -> None:
    """A one-line error naming what to lower when ``members`` replays do not fit in memory."""
    fit = members_that_fit(cfg, device)
    if fit is None or members <= fit:
        return
    need, have = members * replay_bytes_per_member(cfg), available_memory(device) or 0
    raise ConfigError(
        f"replay_buffer.capacity: a population of {members} needs {size_text(need)} of replay "
        f"({replay_rows(cfg)} rows a member) but {size_text(have)} is free on {device.type}; at most {max(fit, 0)} "
        "members fit: lower hydra.launcher.max_members or replay_buffer.capacity"
    )
