"""Run folders stay whole and single-writer; bad devices are one line (issue: hardening)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from tb3rl.errors import ConfigError
from tb3rl.training.job import train_job
from tb3rl.training.run_folder import RunFolderError, exclusive

from .helpers import TINY_RUN, compose_run
from .test_pipeline import run_launcher


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_second_writer_is_refused_and_changes_nothing(tmp_path: Path) -> None:
    with exclusive(tmp_path):
        before = _snapshot(tmp_path)
        with pytest.raises(RunFolderError, match="in use by another run"):
            train_job(compose_run(TINY_RUN, run_dir=tmp_path))
        assert _snapshot(tmp_path) == before
    train_job(compose_run(TINY_RUN, run_dir=tmp_path))  # the lock goes with its holder
    assert (tmp_path / "results.json").is_file()


def test_results_without_a_checkpoint_are_not_overwritten(tmp_path: Path) -> None:
    (tmp_path / "results.json").write_text('{"mine": true}')
    result = run_launcher([*TINY_RUN, f"run_dir={tmp_path}"], cwd=tmp_path)
    assert result.returncode != 0 and "holds results.json but no checkpoint" in result.stderr.splitlines()[-1]
    assert (tmp_path / "results.json").read_text() == '{"mine": true}'


def test_evaluating_into_a_training_run_is_refused(tmp_path: Path) -> None:
    run = tmp_path / "run"
    train_job(compose_run(TINY_RUN, run_dir=run))
    before = _snapshot(run)
    result = run_launcher([f"checkpoint={run}/checkpoint.pt", f"out_dir={run}"], cwd=tmp_path, script="evaluate.py")
    assert result.returncode != 0 and "already holds a run's results or checkpoint" in result.stderr
    assert _snapshot(run) == before


@pytest.mark.parametrize(
    "damaged",
    ['{"algo": "ddq', "[1, 2]", '{"algo": "ddqn", "world": "first", "seed": 0, "eval": {"success_rate": -3}}'],
    ids=["truncated", "a list", "impossible values"],
)
def test_a_damaged_results_file_is_evaluated_again_on_resume(tmp_path: Path, damaged: str) -> None:
    train_job(compose_run(TINY_RUN, run_dir=tmp_path))
    whole = json.loads((tmp_path / "results.json").read_text())
    (tmp_path / "results.json").write_text(damaged)  # a kill in an old-style write, or a hand edit
    train_job(compose_run([*TINY_RUN, "resume=true"], run_dir=tmp_path))
    assert json.loads((tmp_path / "results.json").read_text()) == whole
    assert not list(tmp_path.glob("*.tmp"))


def test_results_are_written_after_everything_else(tmp_path: Path) -> None:
    train_job(compose_run(TINY_RUN, run_dir=tmp_path))
    results = (tmp_path / "results.json").stat().st_mtime_ns
    for name in ("trajectories.json", "test_trajectories.png", "timing.json", "learning_curve.png"):
        assert (tmp_path / name).stat().st_mtime_ns <= results, name


@pytest.mark.parametrize(
    "device", [pytest.param("mps", marks=pytest.mark.slow), pytest.param("tpu", marks=pytest.mark.slow), "cuda:x"]
)
def test_an_unsupported_device_is_one_line(tmp_path: Path, device: str) -> None:
    result = run_launcher([*TINY_RUN, f"device={device}", f"run_dir={tmp_path}"], cwd=tmp_path)
    assert result.returncode != 0
    assert result.stderr.strip().splitlines()[-1].startswith("error: device:"), result.stderr[-500:]
    assert not (tmp_path / "checkpoint.pt").exists()


def test_make_env_on_cuda_without_a_gpu_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    import tb3rl

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(ConfigError, match="CUDA is not available"):
        tb3rl.make_env("first", device="cuda")


# ---- the environments refuse what is outside their spaces and worlds


@pytest.mark.parametrize("action", [-1, 2.7, "3", 5, None, True])
def test_gym_env_refuses_actions_outside_its_space(action: object) -> None:
    import gymnasium as gym

    import tb3rl

    env = gym.make(tb3rl.GYM_ID, world="first")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not in the action space"):
        env.step(action)


def test_gym_env_refuses_a_step_after_the_episode_ended() -> None:
    import gymnasium as gym

    import tb3rl

    env = gym.make(tb3rl.GYM_ID, world="first", max_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        *_, terminated, truncated, _ = env.step(2)
    assert terminated or truncated
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(2)
    env.reset()
    env.step(2)  # a fresh episode steps again


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"pose": (9.0, 9.0, 0.0)}, "outside the arena"),
        ({"pose": (0.6, 0.6, 0.0)}, "inside or against an obstacle"),
        ({"pose": (float("nan"), 0.0, 0.0)}, "finite numbers"),
        ({"pose": (0.0, 0.0)}, "3 finite numbers"),
        ({"goal": (5.0, 5.0)}, "outside the arena"),
        ({"goal": "north"}, "2 finite numbers"),
    ],
)
def test_gym_reset_options_are_checked_against_the_world(options: dict, message: str) -> None:
    import gymnasium as gym

    import tb3rl

    env = gym.make(tb3rl.GYM_ID, world="second")
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options=options)


@pytest.mark.parametrize("action", [-1, 2.7, float("nan"), 7])
def test_nav_env_refuses_bad_actions_by_value(action: float) -> None:
    import tb3rl

    env = tb3rl.make_env("first", num_envs=3)
    td = env.reset()
    actions = torch.tensor([2, action, 1])  # a float action makes the whole tensor float, as a policy might
    with pytest.raises(ValueError, match=r"action .* (out of range|not an integer)"):
        env.step(td.set("action", actions))


def test_an_alias_bomb_in_a_searched_world_file_is_refused_before_hydra_reads_it(tmp_path: Path) -> None:
    (tmp_path / "world").mkdir()
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}]" for i in range(1, 30)]
    (tmp_path / "world" / "bomb.yaml").write_text("\n".join(lines) + "\n")
    result = run_launcher([f"hydra.searchpath=[file://{tmp_path}]", "world=bomb"], cwd=tmp_path, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1].endswith("uses YAML aliases (*name), which it may not")
