"""Export: the TorchScript and ONNX policies give the checkpoint's own Q-values and greedy actions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from tb3rl.export import POLICY_FORMAT_VERSION, STOP_ACTION, export_policy
from tb3rl.population import train_population
from tb3rl.training.evaluate import load_actor

from .helpers import TINY_RUN, compose_run
from .test_pipeline import run_launcher


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run_dir = tmp_path_factory.mktemp("run")
    train_population([compose_run([*TINY_RUN, "world=second", "seed=4"], run_dir=run_dir)])
    return run_dir / "checkpoint.pt"


def _reference(checkpoint: Path, observation: torch.Tensor) -> torch.Tensor:
    """The checkpoint's actor (TorchRL QValueActor, dropout off) on the same observations."""
    actor = load_actor(checkpoint, torch.device("cpu")).actor.eval()
    with torch.no_grad():
        return actor(TensorDict({"observation": observation}, batch_size=[len(observation)]))["action_value"]


@pytest.mark.parametrize("format", ["torchscript", "onnx"])
def test_exported_policy_matches_the_checkpoint(checkpoint: Path, tmp_path: Path, format: str) -> None:
    written = export_policy(checkpoint, tmp_path, format)
    observation = torch.rand(64, 26, generator=torch.Generator().manual_seed(0)) * 2.5
    expected = _reference(checkpoint, observation)
    q_values, action, valid = _run_export(written["policy"], format, observation)
    assert np.allclose(q_values, expected.numpy(), atol=1e-5)
    assert np.array_equal(action, expected.argmax(-1).numpy()) and valid.all()
    meta = json.loads(written["metadata"].read_text())
    assert meta["format_version"] == POLICY_FORMAT_VERSION and meta["outputs"]["valid"] == [None]
    assert meta["inputs"]["observation"] == [None, 26] and meta["outputs"]["q_values"] == [None, 5]
    assert meta["thresholds"] == {"goal_radius_m": 0.25, "collision_distance_m": 0.12}
    assert len(meta["actions"]["angular_velocities_rad_s"]) == 5 and meta["trained_in"] == "second"
    assert not list(tmp_path.glob("*.tmp"))


def _run_export(path: Path, format: str, observation: torch.Tensor) -> tuple[np.ndarray, ...]:
    """(Q-values, actions, validity flags) of an exported policy file, in its own runtime."""
    if format == "torchscript":
        return tuple(out.numpy() for out in torch.jit.load(str(path))(observation))
    import onnxruntime

    return tuple(onnxruntime.InferenceSession(str(path)).run(None, {"observation": observation.numpy()}))


@pytest.mark.parametrize("format", ["torchscript", "onnx"])
def test_an_exported_policy_stops_on_a_non_finite_observation(checkpoint: Path, tmp_path: Path, format: str) -> None:
    written = export_policy(checkpoint, tmp_path, format)
    observation = torch.rand(5, 26, generator=torch.Generator().manual_seed(1)) * 2.5
    observation[1, 3], observation[2, 24], observation[3, 25] = float("nan"), float("inf"), -float("inf")
    observation[4] = 3e38  # finite, but the Q-values overflow
    q_values, action, valid = _run_export(written["policy"], format, observation)
    finite_q = np.isfinite(q_values).all(-1)
    assert valid.tolist() == [True, False, False, False, bool(finite_q[4])] and valid[0]
    assert (action[~valid] == STOP_ACTION).all() and 0 <= action[0] < 5
    meta = json.loads(written["metadata"].read_text())
    assert meta["invalid_rows"]["action"] == STOP_ACTION and "stop" in meta["invalid_rows"]["meaning"]


def test_export_launcher_and_a_bad_format(checkpoint: Path, tmp_path: Path) -> None:
    result = run_launcher([f"checkpoint={checkpoint}", f"out_dir={tmp_path}/a"], cwd=tmp_path, script="export.py")
    assert result.returncode == 0, result.stderr[-2000:]
    assert (tmp_path / "a" / "policy.pt").stat().st_size > 0 and (tmp_path / "a" / "policy.json").exists()
    bad = run_launcher(
        [f"checkpoint={checkpoint}", "format=tflite", f"out_dir={tmp_path}/b"], cwd=tmp_path, script="export.py"
    )
    assert bad.returncode == 1
    expected = "error: format: unknown 'tflite' (expected one of ['onnx', 'torchscript'])"
    assert bad.stderr.strip().splitlines()[-1] == expected
    assert not (tmp_path / "b").exists() or not any((tmp_path / "b").glob("policy.*"))


def test_evaluation_videos_animate_the_protocols_own_trials(checkpoint: Path, tmp_path: Path) -> None:
    from PIL import Image

    from tb3rl.training.evaluate import evaluate_checkpoint

    plain, filmed = tmp_path / "plain", tmp_path / "filmed"
    overrides = [f"checkpoint={checkpoint}", "eval.trials_per_goal=1", "eval.save_trajectories=true"]
    evaluate_checkpoint(compose_run(overrides, config_name="evaluate"), plain)
    results = evaluate_checkpoint(
        compose_run([*overrides, "video=true", "video_trials=2"], config_name="evaluate"), filmed
    )
    assert (plain / "results.json").read_bytes() == (filmed / "results.json").read_bytes()  # filming changes nothing
    trajectories = json.loads((filmed / "trajectories.json").read_text())
    gifs = sorted((filmed / "video").iterdir())
    outcomes = [t["outcome"] for t in results["eval"]["trial_outcomes"]]
    assert [g.name for g in gifs] == [f"trial_00{i}_goal{i + 1}_{outcomes[i]}.gif" for i in range(2)]
    for trial, gif in enumerate(gifs):
        with Image.open(gif) as image:
            assert image.n_frames == len(trajectories[trial])  # a frame per pose, start to end
    assert not (plain / "video").exists()


def test_a_c51_policy_exports_the_means_of_its_distributions(tmp_path: Path) -> None:
    from tb3rl.training.job import train_job

    train_job(compose_run([*TINY_RUN, "algo=c51", "world=second"], run_dir=tmp_path / "run"))
    written = export_policy(tmp_path / "run" / "checkpoint.pt", tmp_path / "out", "torchscript")
    agent = load_actor(tmp_path / "run" / "checkpoint.pt", torch.device("cpu"))
    observation = torch.rand(64, 26, generator=torch.Generator().manual_seed(1)) * 2.5
    with torch.no_grad():
        td = agent.actor.eval()(TensorDict({"observation": observation}, batch_size=[64]))
        q_values, action, _ = torch.jit.load(str(written["policy"]))(observation)
    support = torch.linspace(-20.0, 200.0, 51)
    expected = (td["action_value"].exp() * support[:, None]).sum(-2)  # the actor's log-probabilities, as means
    assert torch.allclose(q_values, expected, atol=1e-4)
    assert torch.equal(action, td["action"])
