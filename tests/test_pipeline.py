"""End to end: the literal sweep command, run artefacts, determinism, resume, bad checkpoints."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from tb3rl.training.checkpoint import CheckpointError
from tb3rl.training.job import train_job

from .helpers import TINY_RUN, compose_run, killed_after_a_cut, same_run

ROOT = Path(__file__).resolve().parent.parent


def run_launcher(
    args: list[str], cwd: Path, timeout: float = 300, script: str = "run.py"
) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.run(
        [sys.executable, str(ROOT / "launch" / script), *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )


def test_literal_multirun_command_makes_five_seeded_runs(tmp_path: Path) -> None:
    result = run_launcher(
        ["algo=ddqn", "world=third", "seed=1..5", "multirun", *TINY_RUN, f"hydra.sweep.dir={tmp_path}/sweep"],
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    results = sorted((tmp_path / "sweep").glob("*/results.json"))
    assert len(results) == 5
    seeds = sorted(json.loads(p.read_text())["seed"] for p in results)
    assert seeds == [1, 2, 3, 4, 5]
    assert len({p.parent for p in results}) == 5
    for path in results:
        data = json.loads(path.read_text())
        assert data["algo"] == "ddqn" and data["world"] == "third"
        assert data["eval"]["trials"] == 8


def test_paper_subset_sweep_shares_folders_with_a_larger_sweep(tmp_path: Path) -> None:
    """Job folders are named by overrides alone, so a bigger sweep skips what a subset finished (and a
    resume may take more threads)."""
    tiny = [
        "+experiment=paper",
        "world=first",
        "algo=dqn",
        "train.budget_scale=0.001",
        "eval.trials_per_goal=1",
        "env.max_steps=60",
        f"hydra.sweep.dir={tmp_path}/sweep",
    ]
    first = run_launcher([*tiny, "seed=1"], cwd=tmp_path)
    assert first.returncode == 0, first.stderr[-2000:]
    (folder,) = (tmp_path / "sweep").glob("*seed=1,*")
    assert folder.name.startswith("+experiment=paper,algo=dqn,")  # no job number in front
    before = (folder / "results.json").read_text()
    both = run_launcher([*tiny, "seed=1,2", "resume=true", "train.torch_threads=2"], cwd=tmp_path)
    assert both.returncode == 0, both.stderr[-2000:]
    assert "already finished" in both.stdout
    assert (folder / "results.json").read_text() == before
    assert len(list((tmp_path / "sweep").glob("*/results.json"))) == 2


def test_run_folder_holds_every_artefact(tmp_path: Path) -> None:
    metrics = train_job(compose_run(TINY_RUN, run_dir=tmp_path))
    for name in ("results.json", "checkpoint.pt", "learning_curve.png", "test_trajectories.png", "trajectories.json"):
        assert (tmp_path / name).is_file(), name
    scalars = tmp_path / "csv" / "scalars"
    for name in ("train/episode_reward", "train/success", "train/epsilon", "loss/td", "eval/success_rate"):
        assert (scalars / f"{name}.csv").is_file(), name
    results = json.loads((tmp_path / "results.json").read_text())
    ev = results["eval"]
    assert metrics["success_rate"] == ev["success_rate"]
    assert ev["trials"] == 8 and len(ev["per_goal"]) == 4 and all(g["trials"] == 2 for g in ev["per_goal"])
    assert [t["goal_index"] for t in ev["trial_outcomes"]] == [0, 0, 1, 1, 2, 2, 3, 3]
    assert len(json.loads((tmp_path / "trajectories.json").read_text())) == 8
    assert results["counters"]["frames"] >= 300
    # resuming a finished run (as a resumed sweep does) returns its results without training again
    before = (tmp_path / "results.json").stat().st_mtime_ns
    again = train_job(compose_run([*TINY_RUN, "resume=true"], run_dir=tmp_path))
    assert again == metrics and (tmp_path / "results.json").stat().st_mtime_ns == before


def test_same_seed_same_results_on_cpu(tmp_path: Path) -> None:
    first = tmp_path / "a"
    second = tmp_path / "b"
    train_job(compose_run([*TINY_RUN, "seed=3"], run_dir=first))
    train_job(compose_run([*TINY_RUN, "seed=3"], run_dir=second))
    assert (first / "results.json").read_text() == (second / "results.json").read_text()
    other = tmp_path / "c"
    train_job(compose_run([*TINY_RUN, "seed=4"], run_dir=other))
    a = (first / "csv/scalars/train/episode_reward.csv").read_text()
    assert a == (second / "csv/scalars/train/episode_reward.csv").read_text()
    assert a != (other / "csv/scalars/train/episode_reward.csv").read_text()


def test_periodic_evaluation_leaves_training_unchanged(tmp_path: Path) -> None:
    """The paper experiment evaluates along the way; that must not move training's random streams."""
    plain, evaluated = tmp_path / "plain", tmp_path / "evaluated"
    train_job(compose_run([*TINY_RUN, "seed=5"], run_dir=plain))
    train_job(compose_run([*TINY_RUN, "seed=5", "train.eval_every_episodes=2"], run_dir=evaluated))
    for name in ("episode_reward.csv", "episode_length.csv"):
        assert (plain / "csv/scalars/train" / name).read_text() == (evaluated / "csv/scalars/train" / name).read_text()
    assert json.loads((evaluated / "results.json").read_text())["periodic_eval"]
    plain_eval = json.loads((plain / "results.json").read_text())["eval"]
    assert plain_eval == json.loads((evaluated / "results.json").read_text())["eval"]


@pytest.mark.slow  # a minute; the stacked learner's kill-and-resume test is in test_population.py
def test_resume_after_sigkill_finishes_without_duplicate_rows_and_as_if_uninterrupted(tmp_path: Path) -> None:
    """The TorchRL-loss learner (train.learner=torchrl) killed mid-run and resumed: the uninterrupted run."""
    overrides = [
        "train.learner=torchrl",
        "train.episodes=40",
        "train.progress=false",
        "train.checkpoint_every_episodes=5",
        "replay_buffer.capacity=20000",
        "eval.trials_per_goal=2",
        "env.max_steps=60",
        f"hydra.run.dir={tmp_path}",
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    process = subprocess.Popen(
        [sys.executable, str(ROOT / "launch" / "run.py"), *overrides],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    checkpoint = tmp_path / "checkpoint.pt"
    deadline = time.time() + 240
    while not checkpoint.exists() and time.time() < deadline and process.poll() is None:
        time.sleep(0.2)
    assert process.poll() is None, "the run finished before it could be killed"
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (tmp_path / "results.json").exists()
    refused = run_launcher(overrides, cwd=tmp_path)
    assert refused.returncode != 0 and "resume=true" in refused.stderr
    resumed = run_launcher([*overrides, "resume=true"], cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert "resumed from" in resumed.stdout
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["counters"]["episodes"] >= 40
    for csv in (tmp_path / "csv" / "scalars").rglob("*.csv"):
        steps = [line.split(",")[0] for line in csv.read_text().splitlines()]
        assert len(steps) == len(set(steps)), f"duplicated steps in {csv}"
    episodes = [
        int(float(line.split(",")[0]))
        for line in (tmp_path / "csv/scalars/train/episode_reward.csv").read_text().splitlines()
    ]
    assert episodes == list(range(1, len(episodes) + 1))
    # the checkpoint carries the episode in flight, so the continued run is the uninterrupted one
    whole = tmp_path / "uninterrupted"
    finished = run_launcher([*overrides[:-1], f"hydra.run.dir={whole}"], cwd=tmp_path)
    assert finished.returncode == 0, finished.stderr[-2000:]
    assert json.loads((whole / "results.json").read_text()) == results
    for name in ("episode_reward", "episode_length", "success"):
        csv = Path("csv/scalars/train") / f"{name}.csv"
        assert (whole / csv).read_text() == (tmp_path / csv).read_text(), name


def test_a_fresh_start_drops_the_rows_of_an_attempt_that_left_no_checkpoint(tmp_path: Path) -> None:
    """Killed before its first checkpoint, a run resumed in its folder starts again: its episodes must not
    follow the dead attempt's rows (episode 1 twice in the learning curve)."""
    clean, retried = tmp_path / "clean", tmp_path / "retried"
    train_job(compose_run(TINY_RUN, run_dir=clean))
    stale = retried / "csv/scalars/train"
    stale.mkdir(parents=True)
    (stale / "episode_reward.csv").write_text("1,-20.0\n2,200.0\n")
    (stale / "epsilon.csv").write_text("100,0.9\n")
    train_job(compose_run([*TINY_RUN, "resume=true"], run_dir=retried))
    same_run(clean, retried)
    assert "earlier attempt without a checkpoint" in (retried / "run.log").read_text()


def test_corrupt_checkpoint_is_a_clear_error(tmp_path: Path) -> None:
    (tmp_path / "checkpoint.pt").write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="is unreadable"):
        train_job(compose_run([*TINY_RUN, "resume=true"], run_dir=tmp_path))
    result = run_launcher([*TINY_RUN, "resume=true", f"run_dir={tmp_path}"], cwd=tmp_path)
    assert result.returncode != 0
    assert result.stderr.strip().splitlines()[-1].startswith("error: checkpoint")
    assert (tmp_path / "checkpoint.pt").read_bytes() == b"not a checkpoint at all"  # nothing overwritten


def test_mismatched_checkpoint_names_the_difference(tmp_path: Path) -> None:
    train_job(compose_run(TINY_RUN, run_dir=tmp_path))
    with pytest.raises(CheckpointError, match=r"network.dropout: checkpoint has 0.2, this run has 0.0"):
        train_job(compose_run([*TINY_RUN, "network=mlp3x256", "resume=true"], run_dir=tmp_path))
    with pytest.raises(CheckpointError, match=r"train.learner: checkpoint has 'stacked', this run has 'torchrl'"):
        train_job(compose_run([*TINY_RUN, "train.learner=torchrl", "resume=true"], run_dir=tmp_path))


def test_evaluate_launcher_on_a_saved_agent(tmp_path: Path) -> None:
    train_job(compose_run(TINY_RUN, run_dir=tmp_path / "run"))
    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "launch" / "evaluate.py"),
            f"checkpoint={tmp_path}/run/checkpoint.pt",
            "world=second",
            "eval.trials_per_goal=1",
            f"out_dir={tmp_path}/eval",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    results = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert results["world"] == "second" and results["trained_in"] == "first"
    assert results["eval"]["trials"] == 4


def test_checkpoint_from_an_older_schema_still_resumes(tmp_path: Path) -> None:
    from tb3rl.training.checkpoint import check_compatible

    saved = {"env": {"goal_radius": 0.25}, "seed": 1}
    check_compatible(saved, {"env": {"goal_radius": 0.25, "sim_compile": False}, "seed": 1}, tmp_path)
    with pytest.raises(CheckpointError, match=r"env\.goal_radius"):
        check_compatible(saved, {"env": {"goal_radius": 0.35, "sim_compile": False}, "seed": 1}, tmp_path)


@pytest.mark.slow  # Rainbow's prioritised replay repeats and resumes in tests/test_variants.py, the same steps
def test_prioritised_replay_is_repeatable_and_resumes_exactly(tmp_path: Path) -> None:
    """Its sampler draws from a generator seeded by the run and checkpointed with the priorities: stopped
    at 300 frames and continued to 600, a run is the one that never stopped (so it also repeats)."""
    prioritized = [*TINY_RUN, "replay_buffer.prioritized=true", "train.checkpoint_every_episodes=0"]
    train_job(compose_run([*prioritized, "train.frames=600"], run_dir=tmp_path / "a"))
    csv = Path("csv/scalars/train/episode_reward.csv")
    train_job(compose_run([*prioritized, "train.frames=300"], run_dir=tmp_path / "c"))
    state = torch.load(tmp_path / "c" / "checkpoint.pt", weights_only=True)
    priorities = state["buffer"]["priorities"]["sum"]
    assert priorities.shape[-1] == 300 and priorities.std() > 0
    (tmp_path / "c" / "results.json").unlink()
    train_job(compose_run([*prioritized, "train.frames=600", "resume=true"], run_dir=tmp_path / "c"))
    assert (tmp_path / "c" / csv).read_text() == (tmp_path / "a" / csv).read_text()
    whole, resumed = (json.loads((tmp_path / n / "results.json").read_text()) for n in ("a", "c"))
    assert whole == resumed


def test_several_envs_resume_an_episode_cut_by_a_checkpoint(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Four environments: a checkpoint at one's episode end cuts the others' episodes; killed right
    after it and resumed, their logged rewards and lengths are the uninterrupted run's."""
    args = [*TINY_RUN, "train.num_envs=4", "train.frames=600", "env.max_steps=40"]
    train_job(compose_run(args, run_dir=tmp_path / "whole"))
    handlers = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with killed_after_a_cut(monkeypatch):
        train_job(compose_run(args, run_dir=tmp_path / "killed"))
    # the signals ignored while the notes were written are given back (a caller keeps its Ctrl-C)
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == handlers
    cut = torch.load(tmp_path / "killed" / "checkpoint.pt", weights_only=True)["episodes_in_flight"]
    assert (cut["step_count"] > 0).any()
    train_job(compose_run([*args, "resume=true"], run_dir=tmp_path / "killed"))
    same_run(tmp_path / "whole", tmp_path / "killed")


def test_episode_stats_add_a_cut_episode_s_first_part_to_its_end_only() -> None:
    from tb3rl.training.episode_stats import EpisodeStatsAcrossResume

    stats = EpisodeStatsAcrossResume()
    cut = {"episode_reward": torch.tensor([[5.0], [1.0]]), "step_count": torch.tensor([[3], [2]])}
    stats.load([cut], torch.device("cpu"))
    # two environments, three steps each: env 0's cut episode ends at step 1, its next one at step 2
    column = lambda rows, dtype=torch.float32: torch.tensor(rows, dtype=dtype)[..., None]  # noqa: E731
    following = TensorDict(
        {
            "episode_reward": column([[1, 2, 1], [1, 2, 3]]),
            "step_count": column([[1, 2, 1], [1, 2, 3]], torch.long),
            "done": column([[False, True, True], [False, False, False]], torch.bool),
        },
        batch_size=[2, 3],
    )
    completed = torch.stack([stats.complete(following[:, t]) for t in range(3)], 1)  # the trainer's steps
    assert completed["episode_reward"].squeeze(-1).tolist() == [[6, 7, 1], [2, 3, 4]]
    assert completed["step_count"].squeeze(-1).tolist() == [[4, 5, 1], [3, 4, 5]]
    in_flight = stats.in_flight(slice(None))
    assert in_flight["episode_reward"].flatten().tolist() == [0, 4] and in_flight["step_count"].flatten().tolist() == [
        0,
        5,
    ]
