"""History for the policy (env.frame_stack, env.scan_difference): TorchRL CatFrames' layout, built alike
by the task, the Gymnasium env, evaluation, export and the robot bridge, and saved with an episode."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from torchrl.envs import CatFrames, TransformedEnv

import tb3rl  # noqa: F401  (registers the Gymnasium id)
from tb3rl.bridge.core import Contract, Driver, Odom, Scan
from tb3rl.envs.config import EnvConfig, env_config_from
from tb3rl.envs.nav_env import make_env
from tb3rl.errors import ConfigError
from tb3rl.export import POLICY_FORMAT_VERSION
from tb3rl.history import History
from tb3rl.training.job import train_job

from .helpers import TINY_RUN, compose_run, killed_after_a_cut, same_run

DEG = np.pi / 180


def _actions(steps: int, envs: int) -> torch.Tensor:
    return torch.randint(0, 5, (steps, envs), generator=torch.Generator().manual_seed(1))


def test_frame_stack_is_torchrls_catframes_along_episodes_with_resets() -> None:
    """Four robots, noise on, 20-step episodes (partial resets): env.frame_stack=3 gives, step by step,
    what TorchRL's CatFrames(3) makes of the one-frame environment's observations."""
    settings = {"num_envs": 4, "seed": 5, "max_steps": 20}
    ours = make_env("robotis_stage3", frame_stack=3, **settings)
    torchrl = TransformedEnv(make_env("robotis_stage3", **settings), CatFrames(3, dim=-1, in_keys=["observation"]))
    assert ours.observation_spec["observation"].shape == (4, 78)
    a, b = ours.reset(), torchrl.reset()
    resets = 0
    for action in _actions(70, 4):
        assert torch.equal(a["observation"], b["observation"])
        a, b = ours.step(a.set("action", action)), torchrl.step(b.set("action", action))
        assert torch.equal(a["next", "observation"], b["next", "observation"])
        resets += int(a["next", "done"].sum())
        a, b = ours.step_mdp(a), torchrl.step_mdp(b)
        a, b = ours.maybe_reset(a), torchrl.maybe_reset(b)
    assert resets >= 8  # the partial resets were exercised


def test_scan_difference_is_this_scan_minus_the_last_zero_at_the_start() -> None:
    stacked = make_env("robotis_stage3", num_envs=2, seed=3, frame_stack=2, max_steps=15)
    difference = make_env("robotis_stage3", num_envs=2, seed=3, scan_difference=True, max_steps=15)
    a, b = stacked.reset(), difference.reset()
    for action in _actions(40, 2):
        two, diff = a["observation"], b["observation"]
        assert diff.shape == (2, 50) and torch.equal(diff[:, 24:], two[:, 26:])
        assert torch.equal(diff[:, :24], two[:, 26:50] - two[:, :24])  # zero at a start: both frames the same
        a, _ = stacked.step_and_maybe_reset(a.set("action", action))
        b, _ = difference.step_and_maybe_reset(b.set("action", action))


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["env.frame_stack=0"], r"env.frame_stack: 0 is out of range; expected a number in \[1, 64\]"),
        (["env.frame_stack=2", "env.scan_difference=true"], r"env.scan_difference: expected frame_stack=1 with it"),
    ],
)
def test_a_bad_history_is_one_line(overrides: list[str], message: str) -> None:
    with pytest.raises(ConfigError, match=message) as error:
        env_config_from(compose_run(overrides))
    assert "\n" not in str(error.value)


@pytest.mark.parametrize("history", [{"frame_stack": 3}, {"scan_difference": True}])
def test_the_gymnasium_env_with_history_passes_the_checker_and_renders(history: dict) -> None:
    env = gym.make("tb3rl/TurtleBot3Nav-v0", world="robotis_stage3", render_mode="rgb_array", **history)
    check_env(env.unwrapped, skip_render_check=True)
    observation, _ = env.reset(seed=0)
    size = History(history.get("frame_stack", 1), history.get("scan_difference", False)).size
    assert observation.shape == (size,) and env.observation_space.contains(observation)
    for _ in range(5):
        observation, *_ = env.step(2)
        assert env.observation_space.contains(observation)
    assert env.render().shape[-1] == 3


def _frames_contract(frames: int) -> Contract:
    return Contract.from_env(EnvConfig(frame_stack=frames))


def _scan(value: float) -> Scan:
    return Scan(0.0, DEG, 0.12, 3.5, np.full(360, value, dtype=np.float32))


def test_the_bridge_stacks_frames_as_the_task_and_starts_again_at_a_goal_or_a_stop() -> None:
    seen: list[np.ndarray] = []

    def policy(observation: np.ndarray) -> tuple[np.ndarray, int]:
        seen.append(observation)
        return np.zeros(5, np.float32), 2

    driver = Driver(policy, _frames_contract(3))
    driver.set_goal([2.0, 0.0])
    for k, value in enumerate([1.0, 1.5, 2.0, 2.5]):
        driver.on_odom(Odom(0.01 * k, 0.0, 0.0), 0.2 * k)
        driver.on_scan(_scan(value), 0.2 * k)
        assert driver.step(0.2 * k).reason == "policy"
    frames = [driver.contract.history.current(o) for o in seen]
    assert [o.shape for o in seen] == [(78,)] * 4
    assert np.array_equal(seen[0], np.concatenate([frames[0]] * 3))  # the first frame fills every slot
    assert np.array_equal(seen[1], np.concatenate([frames[0], frames[0], frames[1]]))
    assert np.array_equal(seen[3], np.concatenate(frames[1:4]))
    driver.set_goal([2.0, 1.0])  # a new goal is a new episode
    driver.on_odom(Odom(0.0, 0.0, 0.0), 1.0)
    driver.on_scan(_scan(3.0), 1.0)
    driver.step(1.0)
    assert np.array_equal(seen[-1], np.concatenate([driver.contract.history.current(seen[-1])] * 3))
    assert driver.step(2.0).reason == "stale scan" and driver.previous is None


def test_a_policy_json_whose_history_does_not_add_up_is_refused() -> None:
    history = History(3)
    meta = {"history": history.describe(), "inputs": {"observation": [None, 78]}}
    assert History.from_description(meta["history"], 78) == history
    for bad, size in [({**history.describe(), "frames": 4}, 78), ({"kind": "os.system", "frames": 1}, 26),
                      ({"kind": "frames", "frames": 10**9}, 26), ({"kind": "frames", "frames": True}, 26)]:  # fmt: skip
        with pytest.raises(ValueError, match=r"^history: ") as error:
            History.from_description(bad, size)
        assert "os.system" not in str(error.value)


def test_a_run_with_history_trains_evaluates_exports_and_resumes_exactly(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Stage 3 (turning cylinders), four robots, three frames: killed after a checkpoint that cuts episodes
    and resumed, the run's numbers are the uninterrupted run's; its export says what it expects."""
    from tb3rl.bridge.policy import policy_from_checkpoint
    from tb3rl.export import export_policy

    args = [*TINY_RUN, "world=robotis_stage3", "env.frame_stack=3", "train.num_envs=4", "train.frames=600"]
    args += ["env.max_steps=40"]
    train_job(compose_run(args, run_dir=tmp_path / "whole"))
    with killed_after_a_cut(monkeypatch):
        train_job(compose_run(args, run_dir=tmp_path / "killed"))
    saved = torch.load(tmp_path / "killed" / "checkpoint.pt", weights_only=True)["task"]["last"]["observation"]
    assert saved.shape == (4, 78) and not torch.equal(saved[:, :26], saved[:, 52:])  # a history in flight
    train_job(compose_run([*args, "resume=true"], run_dir=tmp_path / "killed"))
    same_run(tmp_path / "whole", tmp_path / "killed")

    checkpoint = tmp_path / "whole" / "checkpoint.pt"
    paths = export_policy(checkpoint, tmp_path / "export", "torchscript")
    meta = json.loads(paths["metadata"].read_text())
    assert meta["format_version"] == POLICY_FORMAT_VERSION and meta["inputs"]["observation"] == [None, 78]
    assert meta["history"]["kind"] == "frames" and meta["history"]["frames"] == 3
    assert Contract.from_metadata(meta).history == History(3)
    _, contract = policy_from_checkpoint(checkpoint)
    assert contract.history == History(3)
