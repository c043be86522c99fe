"""Checkpoints are data: loading one never runs code, and a damaged one is a one-line error."""

from __future__ import annotations

import os
import pickle
import re
from collections.abc import Callable
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from tb3rl.training.checkpoint import POPULATION_FORMAT, CheckpointError, load_checkpoint
from tb3rl.training.job import train_job

from .helpers import TINY_RUN, compose_run
from .test_pipeline import run_launcher


class _Payload:
    """Unpickling this creates the marker file: what an attacker's checkpoint would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (os.makedirs, (str(self.marker),))


def _write_malicious(path: Path, marker: Path) -> None:
    torch.save({"format": POPULATION_FORMAT, "config": {}, "payload": _Payload(marker)}, path)


def test_a_pickled_payload_is_refused_without_running(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    checkpoint = tmp_path / "checkpoint.pt"
    _write_malicious(checkpoint, marker)
    with pytest.raises(CheckpointError, match="refused without running them"):
        load_checkpoint(checkpoint)
    assert not marker.exists()
    # and the plain pickle of the same object really would run it (the test can fail)
    pickle.loads(pickle.dumps(_Payload(marker)))
    assert marker.exists()


@pytest.mark.parametrize("launcher", ["run", "evaluate"])
def test_launchers_refuse_a_payload_in_one_line(tmp_path: Path, launcher: str) -> None:
    marker = tmp_path / "pwned"
    checkpoint = tmp_path / "checkpoint.pt"
    _write_malicious(checkpoint, marker)
    before = checkpoint.read_bytes()
    if launcher == "run":
        args = [*TINY_RUN, "resume=true", f"run_dir={tmp_path}"]
    else:
        args = [f"checkpoint={checkpoint}", f"out_dir={tmp_path}/eval"]
    result = run_launcher(args, cwd=tmp_path, script=f"{launcher}.py")
    assert result.returncode != 0
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("error: checkpoint") and "refused" in last, result.stderr[-2000:]
    assert not marker.exists()
    assert checkpoint.read_bytes() == before


def test_real_checkpoints_load_weights_only_and_resume(tmp_path: Path) -> None:
    train_job(compose_run(TINY_RUN, run_dir=tmp_path))
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    assert state["format"] == POPULATION_FORMAT and isinstance(state["buffer"], dict)
    (tmp_path / "results.json").unlink()  # pretend the run was killed after its last checkpoint
    assert train_job(compose_run([*TINY_RUN, "resume=true"], run_dir=tmp_path))["success_rate"] is not None


def test_a_checkpoint_with_missing_keys_or_wrong_shapes_is_one_line(tmp_path: Path) -> None:
    train_job(compose_run(TINY_RUN, run_dir=tmp_path))
    (tmp_path / "results.json").unlink()
    path = tmp_path / "checkpoint.pt"
    state = torch.load(path, weights_only=True)
    torch.save({k: v for k, v in state.items() if k != "optimizer"}, path)
    with pytest.raises(CheckpointError, match=r"lacks \['optimizer'\]"):
        train_job(compose_run([*TINY_RUN, "resume=true"], run_dir=tmp_path))
    state["network"][0] = torch.zeros(3, 3)
    torch.save(state, path)
    with pytest.raises(CheckpointError, match="do not fit this population"):
        train_job(compose_run([*TINY_RUN, "resume=true"], run_dir=tmp_path))


def test_a_last_loss_that_is_not_a_number_is_refused_unquoted(tmp_path: Path) -> None:
    """The loss a resume logs until its first update comes from the checkpoint: a number, or one line."""
    train_job(compose_run(TINY_RUN, run_dir=tmp_path))
    (tmp_path / "results.json").unlink()
    path = tmp_path / "checkpoint.pt"
    state = torch.load(path, weights_only=True)
    assert isinstance(state["last_loss"], float)
    torch.save({**state, "last_loss": "evil text"}, path)
    with pytest.raises(CheckpointError, match=r"do not fit this population \(last_loss is not a number\)") as error:
        train_job(compose_run([*TINY_RUN, "resume=true"], run_dir=tmp_path))
    assert "evil" not in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize("counter", [10**9, "3"])
def test_a_torchrl_learner_s_target_counter_out_of_reach_is_refused(tmp_path: Path, counter: object) -> None:
    """A HardUpdate counter the updater never reaches would stop the target copies without a word."""
    args = [*TINY_RUN, "train.learner=torchrl"]
    train_job(compose_run(args, run_dir=tmp_path))
    (tmp_path / "results.json").unlink()
    path = tmp_path / "checkpoint.pt"
    state = torch.load(path, weights_only=True)
    assert isinstance(state["target"]["counter"], int)
    state["target"]["counter"] = counter
    torch.save(state, path)
    with pytest.raises(CheckpointError, match=r"do not fit this population \(target counter is not a whole number"):
        train_job(compose_run([*args, "resume=true"], run_dir=tmp_path))


def _resume_with_buffer(tmp_path: Path, run: list[str], change: Callable[[dict], None]) -> CheckpointError:
    """A finished run's checkpoint, its replay changed, resumed: the one-line error it gives."""
    train_job(compose_run(run, run_dir=tmp_path))
    (tmp_path / "results.json").unlink()
    path = tmp_path / "checkpoint.pt"
    state = torch.load(path, weights_only=True)
    change(state["buffer"])
    torch.save(state, path)
    with pytest.raises(CheckpointError, match="do not fit this population") as error:
        train_job(compose_run([*run, "resume=true"], run_dir=tmp_path))
    assert "\n" not in str(error.value)
    return error.value


def _grow_observation(buffer: dict) -> None:
    buffer["rows"]["observation"] = torch.zeros(buffer["size"], 27)


@pytest.mark.parametrize(
    ("change", "reason"),
    [
        (lambda b: b.update(size=10**9), r"buffer size is not a whole number in \[0, 5000\]"),
        (lambda b: b.update(cursor="7"), r"buffer cursor is not a whole number in \[0, 4999\]"),
        (lambda b: b.update(cursor=b["cursor"] - 1), "buffer cursor is not where a ring of its size writes next"),
        (_grow_observation, r"buffer rows are not this run's transitions \(keys, types or shapes\)"),
    ],
)
def test_a_replay_the_ring_cannot_hold_is_refused(tmp_path: Path, change: Callable[[dict], None], reason: str) -> None:
    """A replay's counts and rows come from the checkpoint: ones that would misplace or misread rows are refused."""
    assert re.search(reason, str(_resume_with_buffer(tmp_path, TINY_RUN, change)))


def test_a_ppo_rollout_saved_full_is_refused(tmp_path: Path) -> None:
    """A full rollout is trained on before any save: a checkpoint holding one was not written by the trainer
    (resumed, its next step would overwrite the rollout's first row)."""
    ppo = [*TINY_RUN, "algo=ppo", "replay_buffer.capacity=64", "replay_buffer.batch_size=32"]

    def fill(buffer: dict) -> None:
        rows = TensorDict(buffer["rows"], [buffer["size"]])
        buffer.update(rows=torch.cat([rows, rows])[:64].to_dict(), size=64, cursor=0)

    assert "the rollout is full, which a checkpoint never saves" in str(_resume_with_buffer(tmp_path, ppo, fill))
