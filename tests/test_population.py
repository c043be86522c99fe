"""Population training: the stacked update's math, member independence, determinism, exact resume."""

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

from tb3rl.analysis.report import write_report
from tb3rl.errors import ConfigError
from tb3rl.population import train_population
from tb3rl.population.loss_learner import LossModuleLearner
from tb3rl.population.stacked import StackedLearner, StackedQNetwork
from tb3rl.training import factories
from tb3rl.training.checkpoint import LAST_SINGLE_TRAINER_COMMIT, POPULATION_FORMAT, SINGLE_RUN_FORMAT, CheckpointError
from tb3rl.training.nstep import STEPS_KEY

from .helpers import TINY_RUN, compose_run, same_run
from .test_pipeline import ROOT, run_launcher

POPULATION_RUN = [*TINY_RUN, "train.frames=400", "env.max_steps=40"]


def _random_batches(members: int, count: int, seed: int = 0) -> list[TensorDict]:
    g = torch.Generator().manual_seed(seed)
    shape = (members, 64)
    batches = [
        TensorDict(
            {
                "observation": torch.randn(*shape, 26, generator=g),
                "action": torch.randint(0, 5, shape, generator=g),
                ("next", "observation"): torch.randn(*shape, 26, generator=g),
                ("next", "reward"): torch.randn(*shape, 1, generator=g),
                ("next", "terminated"): torch.rand(*shape, 1, generator=g) < 0.2,
            },
            batch_size=shape,
        )
        for _ in range(count)
    ]
    for batch in batches:
        batch["next", "done"] = batch["next", "terminated"]
    return batches


@pytest.mark.parametrize(
    ("network", "double", "n_step", "prioritized"),
    [
        ("mlp3x256", False, 1, False),
        ("mlp3x256", True, 1, False),
        ("dueling", True, 1, False),
        ("mlp3x256", True, 3, False),
        ("mlp3x256", True, 1, True),
        ("noisy", True, 1, False),
        pytest.param("noisy", False, 1, False, marks=pytest.mark.slow),
        pytest.param("noisy algo.target_update.kind=soft", True, 1, False, marks=pytest.mark.slow),
        ("noisy network.head=dueling algo.target_update.kind=soft", False, 1, False),
        pytest.param("mlp3x256 algo=c51", False, 1, False, marks=pytest.mark.slow),
        ("mlp3x256 algo=c51", False, 3, True),
        ("noisy algo=rainbow", False, 3, True),
    ],
)
def test_stacked_update_equals_separate_torchrl_updates(
    network: str, double: bool, n_step: int, prioritized: bool
) -> None:
    """P members updated together = the TorchRL-loss learner's P DQNLoss + Adam updates of the same
    networks on the same batches (n-step batches: transitions of 1 to n steps, discounted by TorchRL's
    gamma^m; prioritised ones: importance weights, and the squared TD errors TorchRL writes back as priorities; noisy
    layers: the references get each member's new noise after every update; targets copy it only at
    the authors' episode-end copy, as TorchRL's updaters move parameters only; C51 and Rainbow:
    TorchRL's DistributionalDQNLoss, whose per-sample cross-entropy is the priority)."""
    name, *extra = network.split()
    algo = [] if any(o.startswith("algo=") for o in extra) else [f"algo={'ddqn' if double else 'dqn'}"]
    cfg = compose_run([f"network={name}", *algo, *extra, "algo.target_update.period=3", f"algo.n_step={n_step}"])
    members, steps = 3, 6
    actors = []
    for seed in range(members):
        torch.manual_seed(seed)
        actors.append(factories.make_actor(cfg.network, _spec_env(), torch.device("cpu"), cfg.algo))
    stacked = StackedQNetwork(actors, torch.nn.ReLU, 0.0, cfg.network.head)  # copies the actors' weights
    streams = [torch.Generator().manual_seed(10 + p) for p in range(members)] if cfg.network.noisy else ()
    atoms = cfg.algo.support
    support = torch.linspace(atoms.v_min, atoms.v_max, atoms.atoms) if cfg.algo.loss.distributional else None
    double_dqn = torch.tensor([double] * members)
    learner = StackedLearner(stacked, double_dqn, cfg.algo, cfg.optim, cfg.exploration, streams, support)
    reference_streams = [torch.Generator().manual_seed(20 + p) for p in range(members)]
    parts = [factories.q_parts(cfg.algo, cfg.optim, actor) for actor in actors]
    reference = LossModuleLearner(parts, cfg.network, cfg.optim, cfg.exploration, reference_streams)
    lengths = torch.Generator().manual_seed(1)
    for step, batch in enumerate(_random_batches(members, steps)):
        if step == 2:  # the authors' episode-end copy, for members 0 and 2 (noisy: their noise too)
            learner.copy_targets(torch.tensor([0, 2]))
            reference.copy_targets(torch.tensor([0, 2]))
        if n_step > 1:
            batch[STEPS_KEY] = torch.randint(1, n_step + 1, (members, 64, 1), generator=lengths).float()
        weights = torch.rand(members, 64, generator=lengths) + 0.1 if prioritized else None
        losses = learner.update(batch, None, weights)
        assert torch.allclose(losses, reference.update(batch, None, weights), rtol=1e-4, atol=1e-6)
        if prioritized:
            assert torch.allclose(learner.priorities, reference.priorities, rtol=1e-4, atol=1e-5)
            assert reference.priorities.std() > 0
        for p, actor in enumerate(actors if cfg.network.noisy else ()):
            template = factories.make_actor(cfg.network, _spec_env(), torch.device("cpu"), cfg.algo)
            drawn = stacked.member_state(p, template)
            noise = {k: v for k, v in drawn.items() if k.endswith("_epsilon")}
            assert all(not torch.equal(v, actor.state_dict()[k]) for k, v in noise.items())  # new after the update
            actor.load_state_dict(noise, strict=False)
    for p, actor in enumerate(actors):
        template = factories.make_actor(cfg.network, _spec_env(), torch.device("cpu"), cfg.algo)
        mine = stacked.member_state(p, template)
        for key, value in actor.state_dict().items():
            assert torch.allclose(mine[key], value, atol=1e-5), (p, key)


def _spec_env():
    from tb3rl.envs.nav_env import make_env

    return factories.with_episode_stats(make_env("first"))


def _population(root: Path, seeds: list[int], algos: list[str] | None = None, extra: list[str] | None = None) -> Path:
    algos = algos or ["dqn"] * len(seeds)
    cfgs = [
        compose_run([*POPULATION_RUN, f"seed={s}", f"algo={a}", *(extra or [])], run_dir=root / f"{a}_{s}")
        for s, a in zip(seeds, algos, strict=True)
    ]
    train_population(cfgs)
    return root


def test_a_member_does_not_depend_on_its_mates_and_a_single_run_is_a_population_of_one(tmp_path: Path) -> None:
    """Seed 3 between DDQN mates (their third dropout block and double targets beside its plain ones) and
    launch/run.py's single run of it: one run. (The stacked products give a member the same bits at every
    position and population size: tests/test_numerics.py.)"""
    beside = _population(tmp_path / "a", [1, 3, 5], ["ddqn", "dqn", "ddqn"])
    single = run_launcher([*POPULATION_RUN, "algo=dqn", "seed=3", f"hydra.run.dir={tmp_path}/single"], cwd=tmp_path)
    assert single.returncode == 0, single.stderr[-2000:]
    assert "no parameter/buffer could be found" not in single.stderr  # the collector trusts the population policy
    same_run(tmp_path / "single", beside / "dqn_3")
    assert torch.load(tmp_path / "single" / "checkpoint.pt", weights_only=True)["format"] == POPULATION_FORMAT
    # and the members really are different runs
    weights = [
        torch.load(beside / name / "checkpoint.pt", weights_only=True)["network"][0]
        for name in ("ddqn_1", "dqn_3", "ddqn_5")
    ]
    assert not torch.equal(weights[0], weights[1]) and not torch.equal(weights[1], weights[2])


def test_a_population_collects_several_steps_a_batch_and_its_members_stay_independent(tmp_path: Path) -> None:
    """``train.frames_per_batch`` of three steps of two robots: learned after each batch, seed 2 beside seed 1
    as alone; a batch that is not whole steps of every robot is one line."""
    extra = ["train.num_envs=2", "train.frames_per_batch=6"]
    beside = _population(tmp_path / "a", [1, 2], extra=extra)
    alone = _population(tmp_path / "b", [2], extra=extra)
    same_run(beside / "dqn_2", alone / "dqn_2")
    results = json.loads((alone / "dqn_2" / "results.json").read_text())
    assert results["counters"]["frames"] % 6 == 0 and results["counters"]["updates"] > 0
    with pytest.raises(ConfigError, match=r"train\.frames_per_batch: 5 is not a multiple of train\.num_envs 2"):
        _population(tmp_path / "c", [1], extra=["train.num_envs=2", "train.frames_per_batch=5"])


@pytest.mark.parametrize(
    ("algos", "backend"),
    [
        (["dqn", "ddqn", "dqn"], "torch"),
        # pymunk's robots are handed over as they are: its saved state is not bit-exact (solver caches);
        # slow: the hand-over itself is the torch case's
        pytest.param(["dqn", "ddqn", "dqn"], "pymunk", marks=pytest.mark.slow),
        # slow: Rainbow's n-step windows, priorities and noise go over too (the default suite has the replay)
        pytest.param(["rainbow"] * 3, "torch", marks=pytest.mark.slow),
    ],
)
def test_members_left_when_mates_finish_go_on_in_a_smaller_population_as_before(
    algos: list[str], backend: str, tmp_path: Path
) -> None:
    """Episode budgets end at different steps: the members left train on in a population of their own,
    their state (replay included, though checkpoints leave it out here) handed over in memory, and each
    is the run it is alone."""
    budget = ["train.frames=null", "train.episodes=14", "train.checkpoint_buffer=false", f"env.sim={backend}"]
    together = _population(tmp_path / "together", [1, 2, 3], algos, extra=budget)
    logs = [(together / f"{a}_{s}" / "run.log").read_text() for s, a in zip((1, 2, 3), algos, strict=True)]
    assert sum("goes on without its finished mates" in log for log in logs) >= 1  # it did shrink
    assert any("population trainer (3 members" in log and "population trainer (2 members" in log for log in logs)
    # the members that went on in a smaller population (a member that finished first is as alone:
    # test_a_member_does_not_depend_on_its_mates_and_a_single_run_is_a_population_of_one)
    handed_over = [(s, a) for s, a, log in zip((1, 2, 3), algos, logs, strict=True) if "(2 members" in log]
    assert handed_over
    for seed, algo in handed_over:
        alone = _population(tmp_path / f"alone_{seed}", [seed], [algo], extra=budget)
        same_run(together / f"{algo}_{seed}", alone / f"{algo}_{seed}")
        timing = json.loads((together / f"{algo}_{seed}" / "timing.json").read_text())
        assert timing["population"] == [1, 2, 3]


@pytest.mark.slow  # the plain head's independence is in the default suite; this adds the dueling head's mean
def test_a_dueling_member_does_not_depend_on_its_mates_and_evaluates_from_its_checkpoint(tmp_path: Path) -> None:
    from tb3rl.training.evaluate import load_actor

    dueling = ["network=dueling"]
    beside = _population(tmp_path / "a", [2, 3], ["ddqn", "dqn"], extra=dueling)
    alone = _population(tmp_path / "b", [3], extra=dueling)
    same_run(beside / "dqn_3", alone / "dqn_3")
    agent = load_actor(beside / "dqn_3" / "checkpoint.pt", torch.device("cpu"))
    assert agent.trained.network.head == "dueling"  # load_state_dict took every key of the dueling layout
    assert sum(p.numel() for p in agent.actor.parameters()) == 26 * 256 + 256 + 256 * 256 + 256 + 256 * 6 + 6


@pytest.mark.parametrize(
    ("algo", "extra"),
    [("ddqn", []), ("td3", ["train.random_frames=100", "replay_buffer.batch_size=256"])],  # TD3 at its own batch
)
def test_two_threads_train_the_same_numbers_as_one(algo: str, extra: list[str], tmp_path: Path) -> None:
    """``train.torch_threads=2`` gives a population the same bits as one thread under the pinned numerics, so
    a population alone on a machine may take two of its cores."""
    threads = torch.get_num_threads()
    try:
        one = _population(tmp_path / "one", [1, 2], [algo] * 2, [*extra, "train.torch_threads=1"])
        two = _population(tmp_path / "two", [1, 2], [algo] * 2, [*extra, "train.torch_threads=2"])
    finally:
        torch.set_num_threads(threads)
    for seed in (1, 2):
        same_run(one / f"{algo}_{seed}", two / f"{algo}_{seed}")


@pytest.mark.slow  # the default suite has determinism (test_pipeline) and a member equal alone and beside mates
def test_population_is_deterministic_and_reports(tmp_path: Path) -> None:
    first = _population(tmp_path / "a", [1, 2], ["dqn", "ddqn"])
    second = _population(tmp_path / "b", [1, 2], ["dqn", "ddqn"])
    for name in ("dqn_1", "ddqn_2"):
        same_run(first / name, second / name)
        assert (first / name / "checkpoint.pt").is_file() and (first / name / "test_trajectories.png").is_file()
    report = write_report([first], tmp_path / "report")
    assert report["runs"] == 2 and {r["algo"] for r in report["rows"]} == {"dqn", "ddqn"}


def test_jobs_of_different_configs_cannot_share_a_population(tmp_path: Path) -> None:
    cfgs = [
        compose_run([*POPULATION_RUN, "world=first"], run_dir=tmp_path / "a"),
        compose_run([*POPULATION_RUN, "world=second"], run_dir=tmp_path / "b"),
    ]
    with pytest.raises(ConfigError, match="differ only in seed and algo"):
        train_population(cfgs)


@pytest.mark.slow  # the default suite evaluates a saved (population) agent in test_pipeline
def test_population_checkpoint_evaluates_with_the_evaluate_launcher(tmp_path: Path) -> None:
    run = _population(tmp_path, [1])
    result = run_launcher(
        [f"checkpoint={run}/dqn_1/checkpoint.pt", "eval.trials_per_goal=1", f"out_dir={tmp_path}/eval"],
        cwd=tmp_path,
        script="evaluate.py",
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert json.loads((tmp_path / "eval" / "results.json").read_text())["eval"]["trials"] == 4


SWEEP = [
    "seed=1..3",
    "multirun",
    "train.episodes=24",
    "train.progress=false",
    "train.checkpoint_every_episodes=4",
    "replay_buffer.capacity=20000",
    "eval.trials_per_goal=2",
    "env.max_steps=60",
    "hydra.launcher.n_jobs=1",
]


@pytest.mark.slow  # the default suite resumes populations in test_pipeline's and test_variants' cases
def test_population_sweep_resumes_after_sigkill_as_if_uninterrupted(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    args = [*SWEEP, f"hydra.sweep.dir={sweep}"]
    process = subprocess.Popen(
        [sys.executable, str(ROOT / "launch" / "run.py"), *args],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    deadline = time.time() + 240
    while len(list(sweep.glob("*/checkpoint.pt"))) < 3 and time.time() < deadline and process.poll() is None:
        time.sleep(0.2)
    time.sleep(1.0)  # somewhere past the first checkpoint round
    assert process.poll() is None, "the sweep finished before it could be killed"
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not list(sweep.glob("*/results.json"))
    resumed = run_launcher([*args, "resume=true"], cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert resumed.stdout.count("resumed from") == 3
    whole = tmp_path / "whole"
    finished = run_launcher([*SWEEP, f"hydra.sweep.dir={whole}"], cwd=tmp_path)
    assert finished.returncode == 0, finished.stderr[-2000:]
    for folder in sorted(sweep.glob("*seed=*")):
        same_run(folder, whole / folder.name)
    again = run_launcher([*args, "resume=true"], cwd=tmp_path)
    assert again.returncode == 0 and again.stdout.count("already finished") == 3


def test_a_bad_value_in_a_population_sweep_is_one_line(tmp_path: Path) -> None:
    composed = run_launcher([*SWEEP, "train.num_envs=0", f"hydra.sweep.dir={tmp_path}/a"], cwd=tmp_path)
    assert composed.returncode == 2  # the first value of every sweep is checked before any job starts
    message = "error: train.num_envs: 0 is out of range; expected a number in [1, inf)"
    assert composed.stderr.strip().splitlines()[-1] == message
    # a later value of a sweep fails in its own population, in one line, after the others finish
    args = [a for a in SWEEP if not a.startswith(("seed=", "train.episodes="))]
    args += ["seed=1", "train.episodes=4", "train.num_envs=1,0"]
    swept = run_launcher([*args, f"hydra.sweep.dir={tmp_path}/b"], cwd=tmp_path)
    assert swept.returncode == 1 and swept.stderr.strip().splitlines()[-1] == message
    assert len(list((tmp_path / "b").glob("*/results.json"))) == 1


def test_a_single_trainer_checkpoint_evaluates_but_is_not_continued(tmp_path: Path) -> None:
    """A ``tb3rl-checkpoint/1`` file (docs/results/full) still loads for evaluation; a resume of it is
    refused in one line naming the last commit that trains it."""
    from tb3rl.training.evaluate import load_actor
    from tb3rl.training.job import train_job

    train_job(compose_run(TINY_RUN, run_dir=tmp_path))
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    keys = ("config", "actor", "loss", "optimizer", "counters", "recent_success", "periodic_eval", "rng")
    old = {key: state.get(key, {}) for key in keys}  # the single trainer's keys, the actor's layout the same
    torch.save({**old, "format": SINGLE_RUN_FORMAT}, tmp_path / "checkpoint.pt")
    agent = load_actor(tmp_path / "checkpoint.pt", torch.device("cpu"))
    assert all(torch.equal(value, state["actor"][key]) for key, value in agent.actor.state_dict().items())
    (tmp_path / "results.json").unlink()  # killed after its last checkpoint
    with pytest.raises(CheckpointError) as refused:
        train_job(compose_run([*TINY_RUN, "resume=true"], run_dir=tmp_path))
    message = str(refused.value)
    assert "\n" not in message and f"continue it with commit {LAST_SINGLE_TRAINER_COMMIT}" in message


def test_checkpoints_without_the_buffer_are_light_and_still_resume(tmp_path: Path, capsys) -> None:
    from tb3rl.training.job import train_job

    sizes = {}
    for keep in (True, False):
        run_dir = tmp_path / str(keep)
        args = [*TINY_RUN, f"train.checkpoint_buffer={str(keep).lower()}"]
        train_job(compose_run(args, run_dir=run_dir))
        sizes[keep] = (run_dir / "checkpoint.pt").stat().st_size
        state = torch.load(run_dir / "checkpoint.pt", weights_only=True)
        assert (state["buffer"] is None) == (not keep)
    assert sizes[True] - sizes[False] > 300 * 2 * 26 * 4  # at least the 300 rows' two observations, float32
    (tmp_path / "False" / "results.json").unlink()  # killed after its last checkpoint
    args = [*TINY_RUN, "train.checkpoint_buffer=false", "train.frames=400", "resume=true"]
    train_job(compose_run(args, run_dir=tmp_path / "False"))
    assert "holds no replay buffer" in capsys.readouterr().out
    assert json.loads((tmp_path / "False" / "results.json").read_text())["counters"]["frames"] >= 400


def test_a_population_whose_replay_does_not_fit_is_one_line_and_the_launcher_splits_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hydra_plugins.tb3rl_population.population_launcher import PopulationLauncher
    from tb3rl.population import memory

    frames = [*POPULATION_RUN, "train.frames=600"]
    cfgs = [compose_run([*frames, f"seed={s}"], run_dir=tmp_path / str(s)) for s in (1, 2, 3)]
    per_member = memory.replay_bytes_per_member(cfgs[0])
    assert memory.replay_rows(cfgs[0]) == 600 and per_member == 600 * (2 * 26 + 4) * 4  # the frame budget bounds it
    paper = compose_run(["train.episodes=5000"])
    assert memory.replay_rows(paper) == 1_000_000  # the capacity bounds it
    # room for two members' replays (at the usable share of free memory)
    monkeypatch.setattr(memory, "available_memory", lambda device: int(2.5 * per_member / memory.USABLE_SHARE))
    with pytest.raises(ConfigError) as error:
        train_population(cfgs)
    message = str(error.value)
    assert "\n" not in message and "population of 3" in message and "at most 2 members fit" in message
    assert "hydra.launcher.max_members" in message and "needs 0.4 MiB of replay" in message
    assert not list(tmp_path.glob("*/checkpoint.pt")) and not list(tmp_path.glob("*/results.json"))
    launcher = PopulationLauncher(n_jobs=1, max_members=32)
    assert launcher._population_size(cfgs[0], jobs=3, all_jobs=3) == 2
    assert PopulationLauncher(n_jobs=2, max_members=32)._population_size(cfgs[0], jobs=3, all_jobs=3) == 1
    assert PopulationLauncher(n_jobs=1, max_members=2)._population_size(cfgs[0], jobs=3, all_jobs=3) == 2


@pytest.mark.parametrize(
    ("variant", "algos"),
    [
        # all slow; the default suite runs Rainbow (C51, noisy layers, 3-step returns and prioritised
        # replay at once) as a population of one that repeats and resumes (tests/test_variants.py)
        pytest.param("algo.n_step=3", ("dqn", "ddqn"), marks=pytest.mark.slow),
        pytest.param("replay_buffer=prioritized", ("dqn", "ddqn"), marks=pytest.mark.slow),
        pytest.param("network=noisy", ("dqn", "ddqn"), marks=pytest.mark.slow),
        pytest.param("", ("c51", "c51"), marks=pytest.mark.slow),
        pytest.param("", ("rainbow", "rainbow"), marks=pytest.mark.slow),
        # the TorchRL-loss learner, dropout drawn from each member's own stream: slow, as the default suite
        # has that learner's independence and resume with SAC (tests/test_actor_critic.py) and its DQN
        # updates against the stacked ones (test_stacked_update_equals_separate_torchrl_updates)
        pytest.param("train.learner=torchrl", ("dqn", "ddqn"), marks=pytest.mark.slow),
        pytest.param("train.learner=torchrl", ("rainbow", "rainbow"), marks=pytest.mark.slow),
    ],
)
def test_a_rainbow_part_in_a_population_is_independent_and_resumes_exactly(
    variant: str, algos: tuple[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """n-step returns, prioritised replay, noisy layers, C51 or all of Rainbow in a population: seed 2
    beside a mate and alone is one run, and a population killed right after a checkpoint and resumed
    finishes as the uninterrupted one (each member's checkpoint holds its n-step window, its
    priorities or its noise, and the episode it was in the middle of)."""
    from tb3rl.population.trainer import Population

    extra = [*variant.split(), "train.checkpoint_every_episodes=4"]
    first, second = f"{algos[0]}_1", f"{algos[1]}_2"
    whole = _population(tmp_path / "whole", [1, 2], list(algos), extra=extra)
    alone = _population(tmp_path / "alone", [2], [algos[1]], extra=extra)
    same_run(whole / second, alone / second)
    state = torch.load(whole / second / "checkpoint.pt", weights_only=True)
    cfg = compose_run([f"algo={algos[1]}", *extra])
    assert state["n_step"] is None if cfg.algo.n_step == 1 else len(state["n_step"]) == cfg.algo.n_step
    if cfg.replay_buffer.prioritized:
        assert state["buffer"]["priorities"]["sum"].std() > 0  # the updates rewrote them
    save, saves = Population.save, []
    # the tiny run's noisy greedy robots all time out together: no checkpoint falls inside an episode
    mid_episode = not cfg.network.noisy

    def save_then_die(self: Population, members: list) -> None:
        save(self, members)
        saves.append(len(members))
        in_flight = torch.load(self.members[1].checkpoint_path, weights_only=True)["episodes_in_flight"]
        if len(saves) >= 2 and (in_flight["step_count"].item() > 0 or not mid_episode):
            raise KeyboardInterrupt  # killed right after a checkpoint round (not the first) inside seed 2's episode

    monkeypatch.setattr(Population, "save", save_then_die)
    with pytest.raises(KeyboardInterrupt):
        _population(tmp_path / "killed", [1, 2], list(algos), extra=extra)
    monkeypatch.setattr(Population, "save", save)
    assert not list((tmp_path / "killed").glob("*/results.json"))
    cut = torch.load(tmp_path / "killed" / second / "checkpoint.pt", weights_only=True)
    # at its mate's episode end, in the middle of its own
    assert cut["episodes_in_flight"]["step_count"].item() > 0 or not mid_episode
    if cfg.network.noisy and cfg.train.learner == "stacked":
        # the checkpoints hold the noise as the updates redraw it (this one and the final one differ), and
        # the target's as the episode-end copies left it; the resume below must restore both
        assert len(cut["noise"]) == len(cut["target_noise"]) == 3
        assert not torch.equal(cut["noise"][0], state["noise"][0])
    resumed = _population(tmp_path / "killed", [1, 2], list(algos), extra=[*extra, "resume=true"])
    for name in (first, second):
        same_run(whole / name, resumed / name)
