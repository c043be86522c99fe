"""A corpus of hostile inputs, as an attacker and a tired user would type or send them.

Each class has its table; every entry must be handled cleanly: refused in one line that names the bad
key or value (never quoting a file, never a traceback), or accepted as what it means. Nothing may be
written outside the folders the user named, and a rejected call leaves its object usable. The tables'
sizes are the corpus's counts (``corpus_counts``).
"""

from __future__ import annotations

import copy
import json
import math
import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

import tb3rl
from tb3rl.bridge.core import Contract, Driver, Odom
from tb3rl.cli import composition_error, output_folder_error, rewrite_argv
from tb3rl.config import CONF_DIR
from tb3rl.errors import UserInputError
from tb3rl.training.checkpoint import POPULATION_FORMAT, CheckpointError, load_checkpoint
from tb3rl.training.evaluate import summarise_trials
from tb3rl.training.results_schema import results_problem
from tb3rl.worlds import WorldError, parse_world

SECRET = "s3cr3t-Zq9-pWn3d"  # stands for a line of a file or a variable that must never be echoed

# ------------------------------------------------------------------ command-line overrides

OVERRIDES = [  # (overrides, a fragment the one-line error must hold)
    (["seed=${oc.env:HOME}"], "seed"),
    (["seed=${oc.env:TB3RL_NOT_SET}"], "seed"),
    (["seed=${seed}"], "seed"),
    (["train.episodes=${train.frames}"], "train.episodes"),
    (["seed=${oc.decode:'[1]'}"], "seed"),
    (["seed=-1"], "seed"),
    (["seed=1e30"], "seed"),
    (["seed=nan"], "seed"),
    (["seed=true"], "seed"),
    (["seed=[1,2]"], "seed"),
    (["seed=9223372036854775808"], "seed"),
    (["seed=abc"], "seed"),
    (["train.episodes=0"], "train.episodes"),
    (["train.episodes=-5"], "train.episodes"),
    (["train.episodes=null", "train.frames=null"], "train"),
    (["train.frames=0"], "train.frames"),
    (["train.num_envs=0"], "train.num_envs"),
    (["train.num_envs=1e9"], "train.num_envs"),
    (["train.budget_scale=0"], "train.budget_scale"),
    (["train.budget_scale=inf"], "train.budget_scale"),
    (["train.updates_per_frame=-1"], "train.updates_per_frame"),
    (["train.torch_threads=0"], "train.torch_threads"),
    (["train.learner=fast"], "train.learner"),
    (["eval.trials_per_goal=0"], "eval.trials_per_goal"),
    (["eval.epsilon=1.5"], "eval.epsilon"),
    (["algo.gamma=nan"], "algo.gamma"),
    (["algo.gamma=1.01"], "algo.gamma"),
    (["algo.n_step=0"], "algo.n_step"),
    (["algo.target_update.period=0"], "algo.target_update.period"),
    (["algo.support.atoms=1"], "algo.support.atoms"),
    (["optim.lr=0"], "optim.lr"),
    (["optim.lr=-inf"], "optim.lr"),
    (["optim.max_grad_norm=0"], "optim.max_grad_norm"),
    (["network.hidden_sizes=[0]"], "network.hidden_sizes"),
    (["network.hidden_sizes=[1000000]"], "network.hidden_sizes"),
    (["network.dropout=1"], "network.dropout"),
    (["network.head=cnn"], "network.head"),
    (["replay_buffer.capacity=10", "replay_buffer.batch_size=64"], "replay_buffer.capacity"),
    (["replay_buffer.alpha=2"], "replay_buffer.alpha"),
    (["exploration.eps_init=0.1", "exploration.eps_end=0.5"], "exploration.eps_end"),
    (["exploration.decay=0"], "exploration.decay"),
    (["env.max_steps=0"], "env.max_steps"),
    (["env.lidar_noise_std=-1"], "env.lidar_noise_std"),
    (["env.sim=bullet"], "env.sim"),
    (["device=tpu"], "device"),
    (["logger=mlflow"], "mlflow"),
    (["world=../../etc/passwd"], "world"),
    (["world=nowhere"], "world"),
    (["world=/nonexistent/w.yaml"], "world"),
    (["algo=sarsa"], "algo"),
    (["trian.episodes=3"], "trian"),
    (["+unknown_key=1"], "unknown_key"),
    (["hydra.launcher.n_jobs=0"], "hydra.launcher.n_jobs"),
    (["hydra.launcher.max_members=-2"], "hydra.launcher.max_members"),
    (["hydra.launcher.max_jobs=0"], "hydra.launcher.max_jobs"),
    (["hydra.launcher.bogus=1"], "bogus"),
    (["hydra/launcher=bogus"], "bogus"),
    (["hydra/sweeper=bogus"], "bogus"),
    (["--multirun", "seed=range(0,3000)"], "hydra.launcher.max_jobs"),
    (["--multirun", "seed=range(0,30)", "algo=dqn,ddqn", "world=first,second,third", "train.num_envs=1,2,3"], "540"),
    (["algo=ddqn,,x"], "algo=ddqn,,x"),
    (["seed=2", "train.start_from=runs/algo=dqn,seed=1/checkpoint.pt"], "\"train.start_from='runs/algo=dqn,seed=1/"),
]


@pytest.mark.parametrize(("overrides", "fragment"), OVERRIDES, ids=[" ".join(o) for o, _ in OVERRIDES])
def test_a_hostile_override_is_one_line_naming_it(overrides: list[str], fragment: str) -> None:
    message = composition_error(str(CONF_DIR), "config", overrides)
    assert message is not None and "\n" not in message and fragment in message, message
    assert "/root" not in message and os.environ.get("HOME", "/root") not in message.replace("${oc.env:HOME}", "")


def test_an_empty_range_is_one_line() -> None:
    with pytest.raises(SystemExit, match="is empty"):
        rewrite_argv(["seed=5..1"])


FOLDERS = ["file", "under a file", "/dev/null", "a link inside", "a fifo inside", "a link itself"]


@pytest.mark.parametrize("kind", FOLDERS)
def test_an_output_folder_that_cannot_be_one_is_one_line(tmp_path: Path, kind: str) -> None:
    target = tmp_path / "elsewhere"
    target.write_text(SECRET)
    folder = tmp_path / "out"
    if kind == "file":
        folder.write_text("")
    elif kind == "under a file":
        (tmp_path / "plain").write_text("")
        folder = tmp_path / "plain" / "out"
    elif kind == "/dev/null":
        folder = Path("/dev/null")
    elif kind == "a link itself":
        folder.symlink_to(target)
    else:
        folder.mkdir()
        if kind == "a link inside":
            (folder / "run.log").symlink_to(target)
        else:
            os.mkfifo(folder / "results.json")
    for key in ("hydra.run.dir", "run_dir", "hydra.sweep.dir", "out_dir"):
        message = output_folder_error([f"{key}={folder}"])
        assert message is not None and "\n" not in message and SECRET not in message, (key, message)
    assert target.read_text() == SECRET


# ------------------------------------------------------------------ world mappings


def _world(**changes: Any) -> dict[str, Any]:
    data: dict[str, Any] = {
        "name": "hostile",
        "arena": {"x": [-2.0, 2.0], "y": [-2.0, 2.0]},
        "start": {"x": 0.0, "y": 0.0},
        "goal_region": {"x": [-1.5, 1.5], "y": [-1.5, 1.5]},
        "test_goals": [[1.0, 1.0]],
        "obstacles": [{"kind": "circle", "center": [-1.0, 1.0], "radius": 0.2}],
    }
    data.update(changes)
    return data


RING = [
    {"kind": "segment", "start": [0.6, 0.6], "end": [0.6, 1.4]},
    {"kind": "segment", "start": [0.6, 1.4], "end": [1.4, 1.4]},
    {"kind": "segment", "start": [1.4, 1.4], "end": [1.4, 0.6]},
    {"kind": "segment", "start": [1.4, 0.6], "end": [0.6, 0.6]},
]
WORLDS = {
    "name is binary": _world(name=b"hello"),
    "name is a path": _world(name="../../etc/passwd"),
    "name is a secret line": _world(name=SECRET + ":0:99999:7:::"),
    "name is a list": _world(name=[SECRET]),
    "unknown top key": _world(**{SECRET: 1}),
    "arena reversed": _world(arena={"x": [2.0, -2.0], "y": [-2.0, 2.0]}),
    "arena nan": _world(arena={"x": [math.nan, 2.0], "y": [-2.0, 2.0]}),
    "arena huge": _world(arena={"x": [-1e9, 1e9], "y": [-1e9, 1e9]}),
    "arena a string": _world(arena=SECRET),
    "start outside": _world(start={"x": 5.0, "y": 0.0}),
    "start in obstacle": _world(start={"x": -1.0, "y": 1.0}),
    "start yaw inf": _world(start={"x": 0.0, "y": 0.0, "yaw": math.inf}),
    "start a secret string": _world(start={"x": SECRET, "y": 0.0}),
    "goal region outside": _world(goal_region={"x": [-3.0, 3.0], "y": [-1.0, 1.0]}),
    "no test goals": _world(test_goals=[]),
    "test goal in obstacle": _world(test_goals=[[-1.0, 1.0]]),
    "test goal outside": _world(test_goals=[[9.0, 9.0]]),
    "test goal of 3 numbers": _world(test_goals=[[1.0, 1.0, 1.0]]),
    "test goal walled off": _world(obstacles=RING),
    "obstacle unknown kind": _world(obstacles=[{"kind": "star", "center": [0.5, 0.5]}]),
    "obstacle negative radius": _world(obstacles=[{"kind": "circle", "center": [-1.0, 1.0], "radius": -0.2}]),
    "obstacle outside": _world(obstacles=[{"kind": "circle", "center": [5.0, 5.0], "radius": 0.2}]),
    "obstacle box zero size": _world(obstacles=[{"kind": "box", "center": [-1.0, 1.0], "size": [0.0, 0.0]}]),
    "obstacle polygon of 2": _world(obstacles=[{"kind": "polygon", "points": [[-1.0, 1.0], [-1.2, 1.2]]}]),
    "obstacle secret key": _world(obstacles=[{"kind": "circle", "center": [-1.0, 1.0], "radius": 0.2, SECRET: 1}]),
    "obstacles a mapping": _world(obstacles={"kind": "circle"}),
    "too many obstacles": _world(obstacles=[{"kind": "circle", "center": [-1.0, 1.0], "radius": 0.01}] * 1001),
    "paper_episodes negative": _world(paper_episodes=-3),
    "paper_episodes a string": _world(paper_episodes=SECRET),
    "not a mapping": [SECRET],
}


@pytest.mark.parametrize("case", list(WORLDS))
def test_a_hostile_world_is_one_line_that_quotes_nothing(case: str) -> None:
    with pytest.raises(WorldError) as caught:
        parse_world(copy.deepcopy(WORLDS[case]))
    message = str(caught.value)
    assert "\n" not in message and SECRET not in message and "passwd" not in message, message


# ------------------------------------------------------------------ results.json


def _results() -> dict[str, Any]:
    goals = [[1.0, 1.0], [-1.0, -1.0]]
    trials = [{"goal_index": i % 2, "outcome": o, "time": 10.0} for i, o in enumerate(["success", "collision"])]
    summary = {**summarise_trials(trials, goals), "epsilon": 0.1, "trials_per_goal": 1, "trial_outcomes": trials}
    return {
        "algo": "ddqn",
        "world": "first",
        "seed": 3,
        "counters": {"frames": 10, "episodes": 1, "updates": 5},
        "final_train_success_rate_100": 0.5,
        "eval": summary,
        "periodic_eval": [{"episode": 1, "success_rate": 0.5}],
    }


def _set(path: str, value: Any) -> dict[str, Any]:
    data = _results()
    node: Any = data
    *parents, leaf = path.split(".")
    for part in parents:
        node = node[int(part)] if isinstance(node, list) else node[part]
    if value is KeyError:
        del node[leaf]
    else:
        node[int(leaf) if isinstance(node, list) else leaf] = value
    return data


RESULTS = {
    "success rate -3": _set("eval.success_rate", -3),
    "success rate nan": _set("eval.success_rate", math.nan),
    "success rate inf": _set("eval.success_rate", math.inf),
    "success rate a string": _set("eval.success_rate", "100 %"),
    "success rate missing": _set("eval.success_rate", KeyError),
    "time negative": _set("eval.time_mean_all", -1.0),
    "time nan": _set("eval.time_std_all", math.nan),
    "time a list": _set("eval.time_mean_all", [1.0]),
    "trials zero": _set("eval.trials", 0),
    "trials a bool": _set("eval.trials", True),
    "trials disagree": _set("eval.trials", 7),
    "trial outcome unknown": _set("eval.trial_outcomes.0.outcome", "teleported"),
    "trial goal index out of range": _set("eval.trial_outcomes.0.goal_index", 9),
    "trial time inf": _set("eval.trial_outcomes.1.time", math.inf),
    "trial outcomes a mapping": _set("eval.trial_outcomes", {"0": "success"}),
    "per goal a string": _set("eval.per_goal", SECRET),
    "per goal successes above trials": _set("eval.per_goal.0.successes", 5),
    "per goal goal of 3": _set("eval.per_goal.0.goal", [1, 2, 3]),
    "per goal outcomes missing one": _set("eval.per_goal.0.outcomes", {"success": 1}),
    "eval a list": _set("eval", [1, 2]),
    "epsilon 2": _set("eval.epsilon", 2.0),
    "seed negative": _set("seed", -1),
    "seed a float": _set("seed", 1.5),
    "seed 2**70": _set("seed", 2**70),
    "world a path": _set("world", "../../etc/passwd"),
    "world a secret line": _set("world", SECRET + ":0:99999:7:::"),
    "algo empty": _set("algo", ""),
    "algo a number": _set("algo", 7),
    "counters missing": _set("counters", KeyError),
    "episodes negative": _set("counters.episodes", -4),
    "final train rate 1.5": _set("final_train_success_rate_100", 1.5),
    "periodic eval a number": _set("periodic_eval", 3),
    "periodic eval success rate nan": _set("periodic_eval.0.success_rate", math.nan),
    "periodic eval episode a string": _set("periodic_eval.0.episode", "last"),
    "not a mapping": [1, 2, 3],
}


def test_the_corpus_base_results_are_valid() -> None:
    assert results_problem(_results()) is None  # every case below differs from it in one value


@pytest.mark.parametrize("case", list(RESULTS))
def test_malformed_results_are_named_and_skipped_by_the_report(tmp_path: Path, case: str) -> None:
    from tb3rl.analysis.runs import find_runs

    problem = results_problem(RESULTS[case])
    assert problem is not None and "\n" not in problem and SECRET not in problem
    good, bad = tmp_path / "good", tmp_path / "bad"
    for folder, data in ((good, _results()), (bad, RESULTS[case])):
        folder.mkdir()
        (folder / "results.json").write_text(json.dumps(data))
    with pytest.warns(UserWarning, match=r"skipping .*bad.*unreadable results"):
        runs = find_runs([tmp_path])
    assert [run.path for run in runs] == [good]


# ------------------------------------------------------------------ checkpoints


def _checkpoint(tmp_path: Path, state: Any, raw: bytes | None = None) -> Path:
    path = tmp_path / "checkpoint.pt"
    if raw is not None:
        path.write_bytes(raw)
    else:
        torch.save(state, path)
    return path


def _member(**changes: Any) -> dict[str, Any]:
    return {"format": POPULATION_FORMAT, "config": {"seed": 1}, "actor": {}, "counters": {}, **changes}


CHECKPOINTS = {
    "empty file": (None, b""),
    "random bytes": (None, bytes(range(256)) * 8),
    "a zip of nothing": (None, b"PK\x05\x06" + b"\x00" * 18),
    "a text file": (None, (SECRET + "\n").encode() * 10),
    "a list": ([SECRET], None),
    "a foreign format": ({"format": SECRET}, None),
    "no format": ({"config": {}}, None),
    "missing actor": ({k: v for k, v in _member().items() if k != "actor"}, None),
    "config with an env interpolation": (_member(config={"seed": "${oc.env:HOME}"}), None),
    "config with a nested interpolation": (_member(config={"world": {"name": "${oc.env:HOME}"}}), None),
    "config a string": (_member(config=SECRET), None),
    "config with an integer key": (_member(config={1: "x"}), None),
    "config holding a tensor": (_member(config={"seed": torch.zeros(3)}), None),
}


@pytest.mark.parametrize("case", list(CHECKPOINTS))
def test_a_hostile_checkpoint_is_one_line_that_quotes_nothing(tmp_path: Path, case: str) -> None:
    state, raw = CHECKPOINTS[case]
    path = _checkpoint(tmp_path, state, raw)
    with pytest.raises(CheckpointError) as caught:
        load_checkpoint(path, required=("config", "actor", "counters"), formats=(POPULATION_FORMAT,))
    message = str(caught.value)
    assert "\n" not in message and SECRET not in message and "/root" not in message, message


def test_a_checkpoint_whose_config_asks_for_a_huge_network_is_refused_before_building(tmp_path: Path) -> None:
    from tb3rl.population import train_population
    from tb3rl.training.evaluate import load_actor

    from .helpers import TINY_RUN, compose_run

    run = tmp_path / "run"
    train_population([compose_run([*TINY_RUN, "train.frames=100"], run_dir=run)])
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    state["config"]["network"]["hidden_sizes"] = [65536, 65536, 65536]  # 8.6e9 parameters: 34 GB
    torch.save(state, run / "checkpoint.pt")
    with pytest.raises(CheckpointError, match=r"needs .* parameters, the file holds"):
        load_actor(run / "checkpoint.pt", torch.device("cpu"))


# ------------------------------------------------------------------ the environments


def _gym() -> gym.Env:
    return gym.make(tb3rl.GYM_ID, world="second")


GYM_RESETS = [  # (seed, options)
    (2**70, None),
    (-1, None),
    (1.5, None),
    ("0", None),
    (True, None),
    (0, {"goal": [0.6, 0.6]}),  # inside the second world's cylinder
    (0, {"goal": [math.nan, 0.0]}),
    (0, {"goal": [9.0, 9.0]}),
    (0, {"goal": [1.0]}),
    (0, {"goal": SECRET}),
    (0, {"pose": [0.6, 0.6, 0.0]}),
    (0, {"pose": [0.0, 0.0, math.inf]}),
    (0, {"pose": [0.0, 0.0]}),
    (0, {"teleport": [0.0, 0.0]}),
    (0, [1, 2]),
    (0, SECRET),
]


@pytest.mark.parametrize(("seed", "options"), GYM_RESETS)
def test_a_rejected_gym_reset_is_one_line_and_leaves_the_env_usable(seed: Any, options: Any) -> None:
    env = _gym()
    with pytest.raises(ValueError) as caught:
        env.reset(seed=seed, options=options)
    assert "\n" not in str(caught.value)  # a value the caller typed may be quoted
    env.reset(seed=0)
    observation, reward, *_ = env.step(2)
    assert np.isfinite(observation).all() and math.isfinite(reward)


GYM_ACTIONS = [-1, 5, 2.5, math.nan, "2", None, True, [1], np.array([1, 2])]


@pytest.mark.parametrize("action", GYM_ACTIONS, ids=repr)
def test_a_rejected_gym_action_is_one_line_and_leaves_the_episode_usable(action: Any) -> None:
    env = _gym()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    assert np.isfinite(env.step(2)[0]).all()


MAKES = [
    {"render_mode": "bogus"},
    {"render_mode": "ansi"},
    {"lidar_noise_std": -1.0},
    {"max_steps": 0},
    {"no_such_setting": 1},
    {"world": "../../etc/passwd"},
]


@pytest.mark.parametrize("kwargs", MAKES, ids=str)
def test_a_bad_gym_make_is_one_line(kwargs: dict[str, Any]) -> None:
    with pytest.raises((ValueError, TypeError)) as caught:
        gym.make(tb3rl.GYM_ID, **{"world": "second", **kwargs})
    assert "\n" not in str(caught.value)


ENV_BUILDS = [{"num_envs": 0}, {"num_envs": -3}, {"num_envs": 2.5}, {"num_envs": True}, {"seed": 2**70}]


@pytest.mark.parametrize("kwargs", ENV_BUILDS, ids=str)
def test_a_bad_torchrl_env_is_one_line(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ValueError) as caught:
        tb3rl.make_env("second", **kwargs)
    assert "\n" not in str(caught.value)


TORCHRL_ACTIONS = [torch.zeros(2, 5), torch.zeros(2, 1, dtype=torch.long), torch.tensor([7, 0]), torch.tensor([-1, 0])]


@pytest.mark.parametrize("action", TORCHRL_ACTIONS, ids=lambda a: str(list(a.shape)) + str(a.dtype))
def test_a_torchrl_action_of_the_wrong_shape_or_range_is_one_line(action: torch.Tensor) -> None:
    env = tb3rl.make_env("second", num_envs=2)
    td = env.reset()
    td["action"] = action
    with pytest.raises(ValueError, match="action") as caught:
        env.step(td)
    assert "\n" not in str(caught.value)
    td["action"] = torch.tensor([2, 2])
    assert torch.isfinite(env.step(td)["next", "observation"]).all()


# ------------------------------------------------------------------ the robot bridge


def _driver(action: int) -> Driver:
    contract = Contract.from_env(tb3rl.EnvConfig())
    return Driver(lambda observation: (np.zeros(5, np.float32), action), contract)


@pytest.mark.parametrize("action", [-1, 5, 2**40])
def test_a_policy_that_flags_its_input_invalid_stops_the_robot(action: int) -> None:
    driver = _driver(action)
    driver.set_goal([1.0, 0.0])
    driver.scan, driver.scan_time = np.full(24, 2.0, np.float32), 0.0
    driver.on_odom(Odom.from_quaternion(0.0, 0.0, 0.0, 0.0, 0.0, 1.0), 0.0)
    command = driver.step(0.0)
    assert command.is_stop and command.reason == "policy found its input invalid"


GOALS = [[math.nan, 0.0], [0.0], [1e300, 0.0], SECRET, [[1.0, 2.0]], None]


@pytest.mark.parametrize("goal", GOALS, ids=repr)
def test_a_bad_goal_for_the_robot_is_one_line(goal: Any) -> None:
    with pytest.raises(UserInputError) as caught:
        _driver(0).set_goal(goal)
    assert "\n" not in str(caught.value) and SECRET not in str(caught.value)


def corpus_counts() -> dict[str, int]:
    """The corpus's inputs by class (the closing note's table)."""
    return {
        "overrides and output folders": len(OVERRIDES) + 1 + len(FOLDERS) * 4,
        "world mappings": len(WORLDS),
        "results.json": len(RESULTS),
        "checkpoints": len(CHECKPOINTS) + 1,
        "environments": len(GYM_RESETS) + len(GYM_ACTIONS) + len(MAKES) + len(ENV_BUILDS) + len(TORCHRL_ACTIONS),
        "robot bridge": 3 + len(GOALS),
    }
