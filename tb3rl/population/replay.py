"""One replay ring per member, in one TorchRL storage of [capacity, P] rows."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import torch
from tensordict import NestedKey, TensorDict, TensorDictBase
from torch import Tensor
from torchrl.data import LazyTensorStorage, PrioritizedSampler

from tb3rl.training.checkpoint import load_sampler_trees, sampler_trees


class StackedReplay:
    """Every member writes its transitions of a step into the same row; each samples its own indices.

    TorchRL's samplers draw one index stream for the whole storage (and from the global generator);
    members need one each, from their own generator, so that a member's batches do not depend on its mates.
    A row is stored as one flat tensor of the transition's fields side by side (actions and flags are
    small integers, exact in floating point): one gather a batch instead of one per field.
    """

    def __init__(self, capacity: int, members: int, device: torch.device) -> None:
        self.storage = LazyTensorStorage(capacity, device=device)
        self.capacity, self.members = capacity, members
        self.size = 0  # rows written, at most capacity (the same for every member: they write in lockstep)
        self.cursor = 0
        self._member_index = torch.arange(members, device=device)[:, None]
        self.fields: list[tuple[NestedKey, torch.dtype, tuple[int, ...]]] = []  # set by the first rows
        self.dtype = torch.float32

    def extend(self, rows: TensorDictBase) -> None:
        """``rows``: [T, P] transitions, row t of every member."""
        count = rows.shape[0]
        flat = self._flatten(rows)
        if self.cursor + count <= self.capacity:
            # a slice: TorchRL reads a tensor index's last entry back to the host (a device sync per step)
            self.storage.set(slice(self.cursor, self.cursor + count), flat)
        else:
            index = (self.cursor + torch.arange(count)) % self.capacity
            self.storage.set(index.to(self.storage.device) if self.storage.initialized else index, flat)
        self.cursor = (self.cursor + count) % self.capacity
        self.size = min(self.size + count, self.capacity)

    def sample(self, streams: Sequence[torch.Generator], rows: int) -> TensorDictBase:
        """[P, rows] transitions, member p's drawn uniformly by its own generator."""
        index = torch.stack([torch.randint(self.size, (rows,), generator=g, device=g.device) for g in streams]).to(
            self._member_index.device
        )
        return self._unflatten(self.storage.get((index, self._member_index)))

    def in_order(self, envs: int) -> TensorDictBase:
        """[P, envs, steps]: every row written since the last ``clear``, each environment's in time order
        (an on-policy rollout; rows go in a step at a time, ``envs`` rows each)."""
        rows = self._unflatten(self.storage.get(slice(0, self.size)))  # [steps * envs, P]
        return rows.reshape(self.size // envs, envs, self.members).permute(2, 1, 0)

    def clear(self) -> None:
        """Forget every row (an on-policy learner's rollout, once trained on)."""
        self.size, self.cursor = 0, 0

    def refuse_other_fields(self, like: TensorDictBase) -> None:
        """Rows loaded from a checkpoint must be the transitions ``like`` (a step of this run) holds: the same
        keys, types and shapes, or they would be misread."""
        if self.fields and set(self.fields) != set(_fields(like)):
            raise ValueError("buffer rows are not this run's transitions (keys, types or shapes)")

    def _flatten(self, rows: TensorDictBase) -> Tensor:
        if not self.fields:
            self.fields = _fields(rows)
            floats = [dtype for _, dtype, _ in self.fields if dtype.is_floating_point]
            self.dtype = functools.reduce(torch.promote_types, floats, torch.float32)
        batch = rows.batch_size
        return torch.cat([rows[key].reshape(*batch, -1).to(self.dtype) for key, _, _ in self.fields], -1)

    def _unflatten(self, flat: Tensor) -> TensorDict:
        batch, columns, offset = flat.shape[:-1], {}, 0
        for key, dtype, shape in self.fields:
            width = math.prod(shape)
            columns[key] = flat[..., offset : offset + width].to(dtype).view(*batch, *shape)
            offset += width
        return TensorDict(columns, batch_size=batch)

    # ------------------------------------------------------------------ a member's share, for its checkpoint

    def member_state(self, member: int) -> dict:
        rows = (
            self._unflatten(self.storage.get((torch.arange(self.size), member))).cpu().to_dict() if self.size else None
        )
        return {"rows": rows, "cursor": self.cursor, "size": self.size}

    def load_members(self, states: Sequence[dict]) -> None:
        """Members at equal progress: the same size and cursor, their rows side by side. A checkpoint's count
        the ring cannot hold, or one that disagrees with its mates', is refused (it would misplace rows)."""
        size, cursor = states[0]["size"], states[0]["cursor"]
        for key, value, end in (("size", size, self.capacity), ("cursor", cursor, self.capacity - 1)):
            if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= end:
                raise ValueError(f"buffer {key} is not a whole number in [0, {end}]")
        if cursor != size and size < self.capacity:
            raise ValueError("buffer cursor is not where a ring of its size writes next")
        if any(s["size"] != size or s["cursor"] != cursor for s in states):
            raise ValueError("buffer size or cursor differs between members")
        if size:
            rows = [TensorDict(s["rows"], batch_size=[size]) for s in states]
            self.storage.set(torch.arange(size), self._flatten(torch.stack(rows, 1).to(self.storage.device)))
        self.size, self.cursor = size, states[0]["cursor"]


class _Filled:
    """What TorchRL's PrioritizedSampler reads of a storage: its filled length (one member's ring)."""

    ndim = 1

    def __init__(self, size: int) -> None:
        self.size = size

    def __len__(self) -> int:
        return self.size


class StackedPrioritizedReplay(StackedReplay):
    """StackedReplay with one TorchRL PrioritizedSampler a member (its own sum and min trees over
    its ring), drawing from the member's own generator (``streams``): Schaul et al.'s sampling and
    weights as TorchRL computes them, per member."""

    def __init__(
        self, capacity: int, device: torch.device, alpha: float, beta: float, streams: Sequence[torch.Generator]
    ) -> None:
        super().__init__(capacity, len(streams), device)
        self.samplers = [PrioritizedSampler(capacity, alpha, beta) for _ in streams]
        for sampler, stream in zip(self.samplers, streams, strict=True):
            sampler._rng = stream  # TorchRL reads its generator from this attribute (None: numpy's global stream)

    def extend(self, rows: TensorDictBase) -> None:
        index = (self.cursor + torch.arange(rows.shape[0])) % self.capacity
        super().extend(rows)
        for sampler in self.samplers:  # as TorchRL's prioritised buffers: new rows at the default priority
            sampler.extend(index)
            sampler.mark_update(index)

    def sample_weighted(self, rows: int) -> tuple[TensorDictBase, Tensor, Tensor]:
        """[P, rows] transitions, their [P, rows] indices and importance weights, each member's by its priorities."""
        filled, indices, weights = _Filled(self.size), [], []
        for sampler in self.samplers:
            index, info = sampler.sample(filled, rows)
            indices.append(index)
            weights.append(info["priority_weight"].to(torch.float32))
        index = torch.stack(indices).to(self._member_index.device)
        return self._unflatten(self.storage.get((index, self._member_index))), index, torch.stack(weights)

    def update_priorities(self, index: Tensor, priority: Tensor) -> None:
        for sampler, rows, values in zip(self.samplers, index.cpu(), priority.detach().cpu(), strict=True):
            sampler.update_priority(rows, values)

    def member_state(self, member: int) -> dict:
        return {**super().member_state(member), "priorities": sampler_trees(self.samplers[member], self.size)}

    def load_members(self, states: Sequence[dict]) -> None:
        super().load_members(states)
        for sampler, state in zip(self.samplers, states, strict=True):
            load_sampler_trees(sampler, state["priorities"])


def _fields(rows: TensorDictBase) -> list[tuple[NestedKey, torch.dtype, tuple[int, ...]]]:
    """Each leaf of ``rows``: its key, type and shape past the batch dimensions."""
    keys = rows.keys(include_nested=True, leaves_only=True)
    return [(key, rows[key].dtype, tuple(rows[key].shape[rows.batch_dims :])) for key in keys]


def uniform(streams: Sequence[torch.Generator], shape: tuple[int, ...], device: torch.device) -> Tensor:
    """[P, *shape] uniform numbers, member p's from its own generator."""
    return torch.stack([torch.rand(shape, generator=g, device=g.device) for g in streams]).to(device)
