"""What a ``results.json`` must hold before a report or a resume believes it.

A results file is read back from disk (a copied run, an old run, a hand edit), so every value the
readers use is checked for type, range and finiteness: the first problem as one line, naming the key
and what was expected, never quoting the file. Written by hand: the file is ours, a dozen keys, and a
schema library would be a new dependency for one check.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

from tb3rl.ranges import MAX_SEED

OUTCOMES = ("success", "collision", "timeout")  # how a test trial ends
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}")  # an algorithm's or a world's name
MAX_TRIALS = 1_000_000


class BadResults(ValueError):
    """The key and what it should have been."""


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _count(value: Any, high: int = MAX_SEED) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= high


def _expect(ok: bool, key: str, expected: str) -> None:
    if not ok:
        raise BadResults(f"{key}: expected {expected}")


def _fraction(value: Any, key: str, optional: bool = False) -> None:
    _expect((optional and value is None) or (_number(value) and 0 <= value <= 1), key, "a fraction in [0, 1]")


def _seconds(value: Any, key: str, optional: bool = False) -> None:
    _expect((optional and value is None) or (_number(value) and value >= 0), key, "a finite time >= 0")


def _items(data: dict[str, Any], name: str, key: str, check: Callable[[dict[str, Any], str], None]) -> list[Any]:
    """``data[name]``, a list of mappings each passing ``check``; ``key`` is how errors name it."""
    items = data.get(name)
    _expect(isinstance(items, list) and len(items) <= MAX_TRIALS, key, f"a list of at most {MAX_TRIALS} entries")
    for index, item in enumerate(items):
        _expect(isinstance(item, dict), f"{key}[{index}]", "a mapping")
        check(item, f"{key}[{index}]")
    return items


def _per_goal(goal: dict[str, Any], key: str) -> None:
    point = goal.get("goal")
    _expect(isinstance(point, list) and len(point) == 2 and all(map(_number, point)), f"{key}.goal", "[x, y]")
    _expect(_count(goal.get("trials"), MAX_TRIALS), f"{key}.trials", "a count of trials")
    _expect(_count(goal.get("successes"), goal["trials"]), f"{key}.successes", "a count up to its trials")
    _fraction(goal.get("success_rate"), f"{key}.success_rate", optional=True)
    for name in ("time_mean_all", "time_mean_success"):
        _seconds(goal.get(name), f"{key}.{name}", optional=True)
    outcomes = goal.get("outcomes")
    _expect(
        isinstance(outcomes, dict) and set(outcomes) == set(OUTCOMES) and all(_count(n) for n in outcomes.values()),
        f"{key}.outcomes",
        f"a count of each of {list(OUTCOMES)}",
    )


def _trial(trial: dict[str, Any], key: str) -> None:
    _expect(_count(trial.get("goal_index"), MAX_TRIALS), f"{key}.goal_index", "a goal's index")
    _expect(trial.get("outcome") in OUTCOMES, f"{key}.outcome", f"one of {list(OUTCOMES)}")
    _seconds(trial.get("time"), f"{key}.time")
    _seconds(trial.get("obstacle_clock"), f"{key}.obstacle_clock", optional=True)  # moving worlds: at the start


def _periodic(entry: dict[str, Any], key: str) -> None:
    _expect(_count(entry.get("episode")), f"{key}.episode", "an episode count")
    _fraction(entry.get("success_rate"), f"{key}.success_rate")


def check_eval(summary: Any, key: str = "eval") -> None:
    """The test protocol's summary (``evaluate.summarise_trials`` and the protocol's settings)."""
    _expect(isinstance(summary, dict), key, "a mapping")
    _expect(_count(summary.get("trials"), MAX_TRIALS) and summary["trials"] > 0, f"{key}.trials", "a count >= 1")
    _fraction(summary.get("success_rate"), f"{key}.success_rate")
    _fraction(summary.get("epsilon"), f"{key}.epsilon")
    for name in ("time_mean_all", "time_std_all"):
        _seconds(summary.get(name), f"{key}.{name}")
    for name in ("time_mean_success", "time_std_success"):
        _seconds(summary.get(name), f"{key}.{name}", optional=True)
    goals = _items(summary, "per_goal", f"{key}.per_goal", _per_goal)
    trials = _items(summary, "trial_outcomes", f"{key}.trial_outcomes", _trial)
    _expect(len(trials) == summary["trials"], f"{key}.trial_outcomes", f"{summary['trials']} trials")
    _expect(all(t["goal_index"] < len(goals) for t in trials), f"{key}.trial_outcomes", "indices into per_goal")


def check_results(data: Any) -> None:
    """A training run's (or an evaluation's) ``results.json``; raises :class:`BadResults`."""
    _expect(isinstance(data, dict), "results", "a mapping")
    for key in ("algo", "world"):
        _expect(isinstance(data.get(key), str) and NAME.fullmatch(data[key]) is not None, key, "a plain name")
    _expect(_count(data.get("seed")), "seed", f"an integer in [0, {MAX_SEED}]")
    counters = data.get("counters")
    _expect(isinstance(counters, dict), "counters", "a mapping")
    for name in ("frames", "episodes", "updates"):
        _expect(_count(counters.get(name)), f"counters.{name}", "a count >= 0")
    check_eval(data.get("eval"))
    if "trained_in" in data:  # an evaluation of a saved agent: no training history
        trained_in = data["trained_in"]
        _expect(isinstance(trained_in, str) and NAME.fullmatch(trained_in) is not None, "trained_in", "a plain name")
        return
    _fraction(data.get("final_train_success_rate_100"), "final_train_success_rate_100")
    _items(data, "periodic_eval", "periodic_eval", _periodic)


def results_problem(data: Any) -> str | None:
    """Why these results cannot be used, or None."""
    try:
        check_results(data)
    except BadResults as error:
        return str(error)
    return None
