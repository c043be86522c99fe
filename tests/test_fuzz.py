"""Property-based fuzz of the public entry points (slow suite: ``make test-all``).

Whatever a user or a file throws at them, each either works or fails with a UserInputError /
ValueError carrying one line; nothing else escapes, nothing trains on a value outside its range.
"""

from __future__ import annotations

import dataclasses
import math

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
