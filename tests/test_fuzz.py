"""Property-based fuzz of the public entry points (slow suite: ``make test-all``).

Whatever a user or a file throws at them, each either works or fails with a UserInputError /
ValueError carrying one line; nothing else escapes, nothing trains on a value outside its range.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tb3rl
from tb3rl.cli import composition_error
from tb3rl.config import CONF_DIR, RunConfig, register_configs
from tb3rl.envs.config import EnvConfig
from tb3rl.errors import UserInputError
from tb3rl.worlds import WorldError, parse_world

pytestmark = pytest.mark.slow


def _numeric_keys() -> list[tuple[str, dataclasses.Field]]:
    def walk(schema: type, prefix: str) -> list[tuple[str, dataclasses.Field]]:
        found = []
        for item in dataclasses.fields(schema):
            factory = item.default_factory
            if isinstance(factory, type) and dataclasses.is_dataclass(factory):
                found += walk(factory, f"{prefix}{item.name}.")
            elif "range" in item.metadata and "list" not in str(item.type):
                found.append((f"{prefix}{item.name}", item))
        return found

    return walk(RunConfig, "") + walk(EnvConfig, "env.")


NUMERIC_KEYS = _numeric_keys()
numbers = st.one_of(
    st.integers(-(10**12), 10**12),
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0, 1, -1, 0.5, 1e300, -1e-300]),
)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(NUMERIC_KEYS), numbers)
def test_any_numeric_override_composes_or_is_one_line(key_field: tuple, value: float) -> None:
    register_configs()
    key, item = key_field
    text = "nan" if isinstance(value, float) and math.isnan(value) else repr(value)
    text = {"inf": "inf", "-inf": "-inf"}.get(text, text)
    message = composition_error(str(CONF_DIR), "config", [f"{key}={text}"])
    bounds = item.metadata["range"]
    is_int = "int" in str(item.type) and "float" not in str(item.type)
    valid = bounds.contains(float(value)) and not (is_int and not float(value).is_integer())
    if message is None:
        assert valid, (key, value)
    else:
        assert ("\n" not in message and key.split(".")[-1] in message) or "Value" in message, message


def _reals(low: float, high: float) -> st.SearchStrategy[float]:
    return st.one_of(st.floats(low, high), st.sampled_from([math.nan, math.inf, -math.inf]))


points = st.lists(_reals(-50, 50), min_size=0, max_size=3)
obstacle = st.fixed_dictionaries(
    {
        "kind": st.sampled_from(["circle", "box", "segment", "polygon", "star"]),
        "center": points,
        "radius": _reals(-1, 3),
        "size": points,
        "start": points,
        "end": points,
    }
)


@settings(max_examples=300, deadline=None)
@given(
    st.fixed_dictionaries(
        {
            "name": st.text(max_size=5),
            "arena": st.fixed_dictionaries({"x": points, "y": points}),
            "start": st.fixed_dictionaries({"x": st.floats(-5, 5), "y": st.floats(-5, 5)}),
            "goal_region": st.fixed_dictionaries({"x": points, "y": points}),
            "test_goals": st.lists(points, max_size=3),
            "obstacles": st.lists(obstacle, max_size=4),
        }
    )
)
def test_any_world_mapping_parses_or_is_one_line(data: dict) -> None:
    try:
        world = parse_world(data)
    except WorldError as error:
        assert "\n" not in str(error)
        return
    assert world.arena.contains((world.start.x, world.start.y))


@settings(max_examples=200, deadline=None)
@given(
    st.one_of(st.integers(-10, 10), st.floats(allow_nan=True), st.text(max_size=2), st.none(), st.booleans()),
    st.one_of(
        st.none(),
        st.fixed_dictionaries({"pose": st.lists(_reals(-3, 3), max_size=4)}),
        st.fixed_dictionaries({"goal": st.lists(_reals(-3, 3), max_size=3)}),
    ),
)
def test_any_gym_action_and_reset_payload_is_handled(action: object, options: dict | None) -> None:
    env = gym.make(tb3rl.GYM_ID, world="second").unwrapped
    try:
        observation, _ = env.reset(seed=0, options=options)
    except ValueError as error:
        assert "reset options" in str(error)
        return
    assert torch.isfinite(torch.as_tensor(observation)).all()
    try:
        observation, reward, *_ = env.step(action)
    except ValueError as error:
        assert "action" in str(error)
        return
    assert isinstance(action, int) and 0 <= action < 5
    assert math.isfinite(reward) and torch.isfinite(torch.as_tensor(observation)).all()


def test_user_input_errors_are_value_errors() -> None:
    assert issubclass(UserInputError, ValueError)


# ------------------------------------------------------------------ run folders and checkpoints

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70) | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=20,
)
RESULT_PATHS = [
    "seed", "algo", "world", "counters.episodes", "eval.success_rate", "eval.trials", "eval.time_mean_all",
    "eval.per_goal", "eval.per_goal.0.successes", "eval.trial_outcomes.0.time", "eval.trial_outcomes",
    "periodic_eval", "periodic_eval.0.episode", "final_train_success_rate_100", "eval",
]  # fmt: skip


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.sampled_from(RESULT_PATHS), json_values), min_size=1, max_size=3))
def test_any_results_file_is_reported_or_skipped_with_a_warning(tmp_path_factory: Any, changes: list) -> None:
    """Results with random values at the paths the report reads: what passes the schema makes a table."""
    import warnings

    from tb3rl.analysis.runs import find_runs
    from tb3rl.analysis.tables import summarise, table1_cells

    from .test_hostile_inputs import _set

    data = _set(*changes[0])
    for path, value in changes[1:]:
        with contextlib.suppress(KeyError, IndexError, TypeError, ValueError):  # an earlier change broke its parent
            data = _set_in(data, path, value)
    folder = tmp_path_factory.mktemp("results")
    (folder / "results.json").write_text(json.dumps(data))
    with warnings.catch_warnings(record=True):
        try:
            runs = find_runs([folder])
        except UserInputError as error:  # skipped: nothing left to report
            assert "no results.json" in str(error)
            return
    for row in summarise(runs):
        assert all(isinstance(cell, str) for cell in table1_cells(row))


def _set_in(data: Any, path: str, value: Any) -> Any:
    node = data
    *parents, leaf = path.split(".")
    for part in parents:
        node = node[int(part)] if isinstance(node, list) else node[part]
    node[int(leaf) if isinstance(node, list) else leaf] = value
    return data


ENTRY_NAMES = st.sampled_from(
    ["run.log", "results.json", "checkpoint.pt", ".hydra", "csv", "learning_curve.png", "timing.json", ".lock",
     "evaluations", "results.json.tmp", "trajectories.json", "x", "..x", "a b", "ü"]
)  # fmt: skip
ENTRY_KINDS = st.sampled_from(["file", "folder", "link to a file", "link to a folder", "fifo", "dangling link"])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(ENTRY_NAMES, ENTRY_KINDS), min_size=1, max_size=4, unique_by=lambda e: e[0]))
def test_any_run_folder_is_refused_or_written_inside_it(tmp_path_factory: Any, entries: list) -> None:
    """Random entries planted in a run folder: either the folder is refused in one line, or every write a
    run makes stays inside it; a linked file or folder outside is never changed."""
    from tb3rl.files import OUR_FOLDERS, UnsafePathError, refuse_links
    from tb3rl.training.run_folder import note, write_hydra_files, write_json_atomic

    base = tmp_path_factory.mktemp("planted")
    outside_file, outside_dir, run = base / "bashrc", base / "elsewhere", base / "run"
    outside_file.write_text("mine")
    outside_dir.mkdir()
    run.mkdir()
    for name, kind in entries:
        entry = run / name
        if kind == "file":
            entry.write_text("old")
        elif kind == "folder":
            entry.mkdir()
        elif kind == "fifo":
            os.mkfifo(entry)
        else:
            entry.symlink_to({"link to a file": outside_file, "link to a folder": outside_dir}.get(kind, base / "no"))
    misplaced = any(
        kind not in ("file", "folder") or (kind == "file" and name in OUR_FOLDERS) for name, kind in entries
    )
    try:
        refuse_links(run)
        assert not misplaced
        note(run, "a line")
        write_hydra_files(run, {"config.yaml": "a: 1\n"})
        write_json_atomic(run / "results.json", {"a": 1})
    except UnsafePathError as error:  # a link, fifo or misplaced entry: refused, nothing written elsewhere
        assert "\n" not in str(error)
    assert outside_file.read_text() == "mine" and not list(outside_dir.iterdir())


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    st.dictionaries(
        st.text(max_size=10) | st.sampled_from(["format", "config", "actor", "counters"]),
        json_values | st.builds(lambda shape: torch.zeros(shape), st.lists(st.integers(0, 4), max_size=3)),
        max_size=6,
    )
)
def test_any_checkpoint_payload_loads_or_is_one_line(tmp_path: Path, state: dict) -> None:
    from tb3rl.training.checkpoint import POPULATION_FORMAT, CheckpointError, load_checkpoint

    path = tmp_path / "checkpoint.pt"
    torch.save(state, path)
    try:
        loaded = load_checkpoint(path, required=("config", "actor"), formats=(POPULATION_FORMAT,))
    except CheckpointError as error:
        assert "\n" not in str(error)
        return
    assert loaded["format"] == POPULATION_FORMAT and isinstance(loaded["config"], dict)
