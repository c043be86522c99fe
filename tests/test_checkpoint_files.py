"""A population's checkpoints change as one set: a kill while they are written leaves the previous set."""

from __future__ import annotations

import multiprocessing
import os
import signal
from pathlib import Path

import pytest
import torch

from tb3rl.training.checkpoint import POPULATION_FORMAT, load_checkpoint, save_checkpoints


def _states(paths: list[Path], value: int, die_at: int | None = None) -> list[tuple[Path, object]]:
    def state(k: int) -> dict[str, object]:
        if k == die_at:
            os.kill(os.getpid(), signal.SIGKILL)  # the machine taken away mid-write, as at a session's end
        return {"config": {}, "value": torch.tensor(value)}

    return [(path, lambda k=k: state(k)) for k, path in enumerate(paths)]


def _save_and_die(paths: list[Path]) -> None:
    save_checkpoints(_states(paths, 2, die_at=2), POPULATION_FORMAT)


def _values(paths: list[Path]) -> list[int]:
    return [int(load_checkpoint(p, formats=(POPULATION_FORMAT,))["value"]) for p in paths]


def test_a_kill_while_writing_a_set_leaves_every_file_of_the_previous_set(tmp_path: Path) -> None:
    paths = [tmp_path / f"member{k}" / "checkpoint.pt" for k in range(3)]
    save_checkpoints(_states(paths, 1), POPULATION_FORMAT)
    assert _values(paths) == [1, 1, 1]
    writer = multiprocessing.get_context("fork").Process(target=_save_and_die, args=(paths,))
    writer.start()
    writer.join(60)
    assert writer.exitcode == -signal.SIGKILL
    # the first two members' new files were written before the kill; none of them replaced its old one
    assert _values(paths) == [1, 1, 1]
    assert (paths[0].parent / "checkpoint.pt.tmp").is_file()
    save_checkpoints(_states(paths, 3), POPULATION_FORMAT)  # the next save overwrites the leftovers
    assert _values(paths) == [3, 3, 3]
    assert not any(p.with_suffix(".pt.tmp").exists() for p in paths)


def test_an_error_while_writing_a_set_removes_its_temporary_files(tmp_path: Path) -> None:
    paths = [tmp_path / f"member{k}" / "checkpoint.pt" for k in range(2)]
    save_checkpoints(_states(paths, 1), POPULATION_FORMAT)

    def broken() -> dict[str, object]:
        raise OSError("disk full")

    states = [(paths[0], lambda: {"config": {}, "value": torch.tensor(2)}), (paths[1], broken)]
    with pytest.raises(OSError, match="disk full"):
        save_checkpoints(states, POPULATION_FORMAT)
    assert _values(paths) == [1, 1]
    assert not any(p.with_suffix(".pt.tmp").exists() for p in paths)

    class FullDisk:  # torch.save fails half-way through the second file, after writing part of it
        def __reduce__(self) -> tuple:
            raise OSError("disk full while writing")

    states = [(paths[0], lambda: {"config": {}, "value": torch.tensor(2)}), (paths[1], lambda: {"x": FullDisk()})]
    with pytest.raises(OSError, match="disk full while writing"):
        save_checkpoints(states, POPULATION_FORMAT)
    assert _values(paths) == [1, 1]
    assert not any(p.with_suffix(".pt.tmp").exists() for p in paths)


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_a_stop_while_writing_a_set_acts_once_the_whole_set_is_written(tmp_path: Path, stop: int) -> None:
    """A Ctrl-C inside torch.save came out as its zip writer's RuntimeError (a traceback and status 1,
    not the one-line stop): the signal now waits for the set, then acts through its own handler."""
    paths = [tmp_path / f"member{k}" / "checkpoint.pt" for k in range(3)]
    save_checkpoints(_states(paths, 1), POPULATION_FORMAT)

    class Stopped(Exception):
        pass

    def handler(signum: int, frame: object) -> None:
        raise Stopped(signum)

    def stopped_state() -> dict[str, object]:
        signal.raise_signal(stop)
        return {"config": {}, "value": torch.tensor(2)}

    states = [(paths[0], stopped_state), *_states(paths[1:], 2)]
    previous = signal.signal(stop, handler)
    try:
        with pytest.raises(Stopped):
            save_checkpoints(states, POPULATION_FORMAT)
        assert signal.getsignal(stop) is handler
    finally:
        signal.signal(stop, previous)
    assert _values(paths) == [2, 2, 2]
    assert not any(p.with_suffix(".pt.tmp").exists() for p in paths)
