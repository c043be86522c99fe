"""A curriculum: one agent through several worlds, each stage a run folder, resumable, members independent."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from tb3rl.errors import ConfigError
from tb3rl.population.trainer import Population, open_member
from tb3rl.training.checkpoint import CheckpointError
from tb3rl.training.curriculum import train_runs
from tb3rl.training.job import train_job

from .helpers import TINY_RUN, compose_run, killed_after_a_cut, same_run

CURRICULUM = [*TINY_RUN, "curriculum.worlds=[first,second]", "curriculum.episodes=[6,4]", "env.max_steps=40"]
CURRICULUM += ["train.num_envs=2"]
STAGES = ("stage1_first", "stage2_second")


def _members(tmp_path: Path, seeds: list[int], extra: tuple[str, ...] = ()) -> list:
    return [compose_run([*CURRICULUM, f"seed={s}", *extra], run_dir=tmp_path / f"seed{s}") for s in seeds]


def test_each_stage_is_a_run_whose_agent_starts_where_the_last_ended(tmp_path: Path) -> None:
    result = train_job(compose_run(CURRICULUM, run_dir=tmp_path / "run"))
    assert result["stages"] == 2 and result["run_dir"] == str(tmp_path / "run" / STAGES[1])
    summary = json.loads((tmp_path / "run" / "curriculum.json").read_text())["stages"]
    assert [(s["stage"], s["world"]) for s in summary] == [(1, "first"), (2, "second")]
    for folder, world, episodes in zip(STAGES, ("first", "second"), (6, 4), strict=True):
        results = json.loads((tmp_path / "run" / folder / "results.json").read_text())
        assert results["world"] == world and results["counters"]["episodes"] == episodes  # counted per stage
    # the second stage's population, as it is built: the first stage's final agent, replay empty
    checkpoint = tmp_path / "run" / STAGES[0] / "checkpoint.pt"
    first = torch.load(checkpoint, weights_only=True)
    start = [*TINY_RUN, "world=second", "env.max_steps=40", "train.num_envs=2", f"train.start_from={checkpoint}"]
    (tmp_path / "again").mkdir()
    population = Population([open_member(compose_run(start, run_dir=tmp_path / "again"))])
    state = population.learner.member_state(0)
    for built, saved in zip(state["network"] + state["target"], first["network"] + first["target"], strict=True):
        assert torch.equal(built, saved)
    assert torch.equal(state["epsilon"], first["epsilon"]) and state["updates"] == first["updates"] > 0
    assert torch.equal(population.agent_streams[0].get_state(), first["generator"]) and population.replay.size == 0
    population.collector.shutdown()
    assert "its agent starts from" in (tmp_path / "run" / STAGES[1] / "run.log").read_text()


def test_a_member_goes_through_the_stages_as_it_does_alone_and_resumes_across_them(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Seeds 1 and 2 together (they end stage 1 at different update counts, so stage 2 trains them apart),
    and seed 2 alone, killed in stage 2 after a checkpoint that cuts an episode and resumed (stage 1 not
    trained again): seed 2's numbers are the same in every stage."""
    train_runs(_members(tmp_path / "pair", [1, 2]))
    with killed_after_a_cut(monkeypatch, STAGES[1]):
        train_runs(_members(tmp_path / "killed", [2], ("train.checkpoint_every_episodes=1",)))
    train_runs(_members(tmp_path / "killed", [2], ("train.checkpoint_every_episodes=1", "resume=true")))
    for stage in STAGES:  # alone, killed and resumed: seed 2's numbers beside seed 1
        same_run(tmp_path / "pair" / "seed2" / stage, tmp_path / "killed" / "seed2" / stage)


@pytest.mark.parametrize(
    ("overrides", "error", "message"),
    [
        (["curriculum.episodes=[4]"], ConfigError, r"curriculum.episodes: 1 budgets for 2 worlds; expected one per"),
        (["curriculum.frames=[4,5,6]"], ConfigError, r"curriculum.frames: 3 budgets for 2 worlds; expected one per"),
        (["curriculum.episodes=[4,0]"], ConfigError, r"curriculum.episodes: \[4, 0\] is out of range; expected a"),
        (["curriculum.worlds=[first,nowhere]"], Exception, r"unknown world 'nowhere'"),
        (["train.start_from=/no/such.pt"], CheckpointError, r"train.start_from: '/no/such.pt' is not a checkpoint"),
    ],
)
def test_a_bad_curriculum_is_one_line(overrides: list[str], error: type, message: str, tmp_path: Path) -> None:
    with pytest.raises(error, match=message) as raised:
        train_job(compose_run([*CURRICULUM, *overrides], run_dir=tmp_path))
    assert "\n" not in str(raised.value)


def test_an_agent_of_another_network_is_refused_as_a_start(tmp_path: Path) -> None:
    train_job(compose_run([*TINY_RUN, "train.frames=100"], run_dir=tmp_path / "small"))
    start = f"train.start_from={tmp_path / 'small' / 'checkpoint.pt'}"
    with pytest.raises(CheckpointError, match=r"was made with another configuration \(network.dropout"):
        train_job(compose_run([*TINY_RUN, "network=mlp3x256", start], run_dir=tmp_path / "other"))


def test_a_frame_budget_keeps_a_population_stacked_through_the_stages(tmp_path: Path) -> None:
    frames = [a for a in CURRICULUM if not a.startswith("curriculum.episodes")] + ["curriculum.frames=[200,160]"]
    cfgs = [compose_run([*frames, f"seed={s}"], run_dir=tmp_path / f"seed{s}") for s in (1, 2)]
    train_runs(cfgs)
    log = (tmp_path / "seed2" / STAGES[1] / "run.log").read_text()
    assert "population trainer (2 members" in log  # one population: equal update counts carried over
    counters = json.loads((tmp_path / "seed2" / STAGES[1] / "results.json").read_text())["counters"]
    assert counters["frames"] == 160
