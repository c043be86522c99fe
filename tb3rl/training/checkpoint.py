"""Atomic checkpoints that resume a run exactly where it stopped, and refuse to load the wrong one."""

from __future__ import annotations

import contextlib
import os
import pickle
import re
import signal
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from tb3rl.errors import UserInputError, shown
from tb3rl.files import open_for_writing

if TYPE_CHECKING:
    from torchrl.data import PrioritizedSampler

POPULATION_FORMAT = "tb3rl-population-member/1"  # what the trainer writes: one member (tb3rl.population)
# the single trainer's, which trained until this commit: evaluated and reported still, not continued
SINGLE_RUN_FORMAT = "tb3rl-checkpoint/1"
LAST_SINGLE_TRAINER_COMMIT = "e7a8c26"

# the parts of a config that must match for a checkpoint to be continued
IDENTITY_KEYS = (
    "algo",
    "network",
    "world",
    "env",
    "exploration",
    "replay_buffer",
    "optim",
    "seed",
    "train.num_envs",
    "train.learner",  # the learners' checkpoints hold different state (older ones: stacked, not compared)
)


_GLOBAL = re.compile(r"GLOBAL ([A-Za-z_][A-Za-z0-9_.]{0,79})\b")


class CheckpointError(UserInputError):
    """A checkpoint is unreadable, not ours, or made with a different configuration."""


def save_checkpoints(
    states: Iterable[tuple[Path, Callable[[], Mapping[str, Any]]]], format: str = POPULATION_FORMAT
) -> None:
    """Checkpoints that belong together (a population's members, each state built when its turn comes):
    every file written first, then all renamed, so a kill while writing leaves the previous set whole,
    at one moment; only a kill among the renames splits it, and a resume then keeps members of unequal
    progress apart (tb3rl.population.trainer.train_population). Ctrl-C and SIGTERM wait for the set."""
    paths: list[Path] = []
    with _stops_deferred():
        try:
            for path, state in states:
                paths.append(path)  # before writing: a write that fails half-way leaves its file to remove
                _write_temporary(path, state(), format)
        except BaseException:
            for path in paths:
                _temporary(path).unlink(missing_ok=True)
            raise
        for path in paths:
            os.replace(_temporary(path), path)


@contextlib.contextmanager
def _stops_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM act when the block ends, as they would have acted: an interrupt inside
    ``torch.save`` surfaces as its zip writer's RuntimeError, a traceback instead of the one-line stop."""
    if threading.current_thread() is not threading.main_thread():  # only the main thread sets handlers
        yield
        return
    arrived: list[int] = []
    stops = (signal.SIGINT, signal.SIGTERM)
    previous = [signal.signal(stop, lambda signum, _frame: arrived.append(signum)) for stop in stops]
    try:
        yield
    finally:
        for stop, handler in zip(stops, previous, strict=True):
            signal.signal(stop, signal.SIG_DFL if handler is None else handler)
        for signum in dict.fromkeys(arrived):
            signal.raise_signal(signum)


def _temporary(path: Path) -> Path:
    return path.with_suffix(path.suffix + ".tmp")


def _write_temporary(path: Path, state: Mapping[str, Any], format: str) -> Path:
    """``path``'s state, fsynced, beside it under a temporary name (the caller renames it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary(path)
    with open_for_writing(tmp, "wb") as handle:
        torch.save({"format": format, **state}, handle)
        handle.flush()
        os.fsync(handle.fileno())
    return tmp


def load_checkpoint(
    path: Path,
    map_location: torch.device | str = "cpu",
    required: tuple[str, ...] = ("config",),
    formats: tuple[str, ...] = (POPULATION_FORMAT,),
) -> dict[str, Any]:
    """Load with ``weights_only=True``: tensors, numbers and plain containers only, so a crafted
    file (a pickle with a ``__reduce__`` payload) is refused before any of it runs."""
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as error:
        if "GLOBAL" not in str(error):  # not a refused object but bytes that are no pickle: a damaged file
            raise CheckpointError(f"checkpoint '{path}' is unreadable (not a torch file)") from None
        found = _GLOBAL.search(str(error))  # the refused object's dotted name, the one thing quoted from the file
        raise CheckpointError(
            f"checkpoint '{path}' holds objects other than tensors and plain data, refused without running them"
            + (f" (GLOBAL {found[1]})" if found else "")
        ) from None
    except Exception as error:  # torch raises many types for a damaged file; all mean the same here
        # the type only: torch's messages quote bytes of the file
        raise CheckpointError(f"checkpoint '{path}' is unreadable ({type(error).__name__})") from None
    if not isinstance(state, dict) or state.get("format") not in formats:
        found = state.get("format") if isinstance(state, dict) else None
        raise CheckpointError(
            f"checkpoint '{path}' is a {found if found in (SINGLE_RUN_FORMAT, POPULATION_FORMAT) else 'foreign'} "
            f"file, expected {' or '.join(formats)}"
            + (
                f" (the single trainer's, which this version evaluates but does not continue: "
                f"continue it with commit {LAST_SINGLE_TRAINER_COMMIT}, the last that trains it)"
                if found == SINGLE_RUN_FORMAT
                else ""
            )
        )
    missing = [key for key in required if key not in state]
    if missing:
        raise CheckpointError(f"checkpoint '{path}' lacks {missing} (a damaged or foreign file)")
    if "config" in state and not _plain_config(state["config"]):
        raise CheckpointError(
            f"checkpoint '{path}' holds a config that is not plain resolved data (an interpolation '${{...}}', "
            "or a value that is not a string, number, list or mapping): a damaged or foreign file"
        )
    return state


def _plain_config(config: Any) -> bool:
    """A saved config is resolved plain data; an interpolation in it would be resolved on reading (its
    ``${oc.env:...}`` could copy a secret into what we write). Walked without recursion."""
    stack = [config]
    while stack:
        node = stack.pop()
        if isinstance(node, dict):
            if not all(isinstance(key, str) for key in node):
                return False
            stack.extend(node.values())
        elif isinstance(node, list | tuple):
            stack.extend(node)
        elif isinstance(node, str):
            if "${" in node:
                return False
        elif not (node is None or isinstance(node, bool | int | float)):
            return False
    return isinstance(config, dict)


def _lookup(config: Mapping[str, Any], dotted: str) -> Any:
    node: Any = config
    for part in dotted.split("."):
        node = node.get(part) if isinstance(node, Mapping) else None
    return node


def _first_difference(saved: Any, current: Any, prefix: str) -> str | None:
    if isinstance(saved, Mapping) and isinstance(current, Mapping):
        # settings added to (or dropped from) the schema since the checkpoint was written are not
        # compared, so an upgrade of tb3rl does not strand older runs
        for key in sorted(set(saved) & set(current)):
            found = _first_difference(saved.get(key), current.get(key), f"{prefix}.{key}")
            if found:
                return found
        return None
    return None if saved == current else f"{prefix}: checkpoint has {shown(saved)}, this run has {current!r}"


def check_compatible(
    saved_config: Mapping[str, Any], config: Mapping[str, Any], path: Path, keys: tuple[str, ...] = IDENTITY_KEYS
) -> None:
    """Refuse to continue a checkpoint under another configuration (the ``keys`` that must agree)."""
    if not isinstance(saved_config, Mapping):
        raise CheckpointError(f"checkpoint '{path}' holds no config mapping (a damaged or foreign file)")
    for key in keys:
        difference = _first_difference(_lookup(saved_config, key), _lookup(config, key), key)
        if difference:
            raise CheckpointError(f"checkpoint '{path}' was made with another configuration ({difference})")


def csv_row_counts(directory: Path) -> dict[str, int]:
    """Rows in each CSV scalar file, so a resumed run can cut what was written after the checkpoint."""
    return {str(p.relative_to(directory)): sum(1 for _ in p.open()) for p in sorted(directory.rglob("*.csv"))}


def truncate_csv_files(directory: Path, counts: Mapping[str, int]) -> None:
    """Drop rows logged after the checkpoint (a file the counts do not name is emptied)."""
    for path in directory.rglob("*.csv"):
        keep = counts.get(str(path.relative_to(directory)), 0)
        lines = path.read_text().splitlines(keepends=True)
        if len(lines) > keep:
            path.write_text("".join(lines[:keep]))


def sampler_trees(sampler: PrioritizedSampler, filled: int) -> dict:
    """A PrioritizedSampler's filled tree values (priority ** alpha) and running maximum as tensors
    (TorchRL's segment trees do not pickle as tensors, and checkpoints load with weights_only=True)."""
    rows = torch.arange(filled)
    value, index = sampler._max_priority
    return {
        "sum": sampler._sum_tree[rows] if filled else torch.zeros(0),
        "min": sampler._min_tree[rows] if filled else torch.zeros(0),
        "max": (torch.as_tensor(value), torch.as_tensor(index)),
    }


def load_sampler_trees(sampler: PrioritizedSampler, state: dict) -> None:
    """The trees and maximum that ``sampler_trees`` wrote."""
    rows = torch.arange(len(state["sum"]))
    if len(rows):
        sampler._sum_tree[rows] = state["sum"]
        sampler._min_tree[rows] = state["min"]
    sampler._max_priority = tuple(state["max"])
