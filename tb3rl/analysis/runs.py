"""The data model: run folders found and read (each ``results.json`` checked by its schema), and their scores."""

from __future__ import annotations

import functools
import math
import warnings
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tb3rl.errors import UserInputError
from tb3rl.files import UnsafePathError, parse_yaml, read_json, read_regular_text, refuse_links
from tb3rl.training.results_schema import results_problem
from tb3rl.worlds import World, load_world, world_from_config, world_rank


@dataclass
class Run:
    path: Path
    results: dict[str, Any]

    @property
    def key(self) -> tuple[str, str]:
        return self.results["world"], self.results["algo"]

    @functools.cached_property
    def saved_config(self) -> dict[str, Any]:
        """The run's saved ``.hydra/config.yaml`` ({} for a copied run without it), read once."""
        saved = self.path / ".hydra" / "config.yaml"
        if not saved.is_file():
            return {}
        config = parse_yaml(read_regular_text(saved, SAVED_CONFIG_LIMIT), f"report: '{saved}'") or {}
        if not isinstance(config, dict):
            raise UserInputError(f"report: '{saved}' is not a run's config (expected a mapping)")
        return config

    def trajectories(self) -> list[list[list[float]]] | None:
        """Its test trials' x/y paths (``trajectories.json``), one a trial of its results, or None
        where it saved none (``eval.save_trajectories=false``)."""
        path = self.path / TRAJECTORIES
        if not path.is_file():
            return None
        paths = read_json(path)
        trials = len(self.results["eval"]["trial_outcomes"])
        if not (isinstance(paths, list) and len(paths) == trials and all(map(_is_xy_path, paths))):
            raise UserInputError(f"report: '{path}' is not {trials} trials' paths (lists of finite [x, y])")
        return paths

    def world(self) -> World:
        """The world this run was trained in, from its saved config (a built-in's file may have
        changed since: the published third-world runs predate its current layout)."""
        node = self.saved_config.get("world")
        if isinstance(node, dict):
            return world_from_config(node, source=str(self.path / ".hydra" / "config.yaml"))
        return load_world(self.results["world"])

    def evaluations(self) -> dict[str, dict[str, Any]]:
        """Its final network's other evaluations (``launch/evaluate.py runs=... label=...``), by label."""
        found = {}
        for path in sorted((self.path / EVALUATIONS).glob("*/results.json")):
            results = _readable_results(path)
            if results is not None:
                found[path.parent.name] = results
        return found

    def goal_radius(self) -> float | None:
        """The goal threshold it was trained and tested with (drawn to scale), if saved."""
        radius = (self.saved_config.get("env") or {}).get("goal_radius")
        return float(radius) if isinstance(radius, int | float) else None


EVALUATIONS = "evaluations"  # <run>/evaluations/<label>/: launch/evaluate.py runs=<sweep> label=<label>
TRAJECTORIES = "trajectories.json"
SAVED_CONFIG_LIMIT = 1 << 20  # a run's .hydra/config.yaml is a few kB


def _is_xy_path(path: Any) -> bool:
    """A non-empty list of [x, y] pairs of finite numbers."""
    return (
        isinstance(path, list)
        and len(path) > 0
        and all(
            isinstance(xy, list)
            and len(xy) == 2
            and all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in xy)
            for xy in path
        )
    )


def find_runs(paths: list[Path]) -> list[Run]:
    """Every training run folder (one holding results.json) under the given folders, in world, algorithm
    and seed order (not the folders' order, where seed 10 sorts before seed 6), as runs.csv lists them.

    Skipped with a warning that names the folder: an unreadable results.json, an evaluation of a
    saved agent (``launch/evaluate.py`` output), and a second folder with the same world, algorithm
    and seed (a copied run would count twice).
    """
    runs: list[Run] = []
    seen: dict[tuple[str, str, Any], Path] = {}
    for root in paths:
        if not root.exists():
            raise UserInputError(f"report: '{root}' does not exist")
        found = [root / "results.json"] if (root / "results.json").is_file() else sorted(root.rglob("results.json"))
        for path in found:
            if path.parent.parent.name == EVALUATIONS:  # a run's own evaluations: read with the run
                continue
            results = _readable_results(path)
            if results is None or not _holds_no_links(path.parent):
                continue
            if "trained_in" in results:
                warnings.warn(
                    f"report: skipping {path.parent}: an evaluation of a saved agent, not a training run", stacklevel=2
                )
                continue
            key = (results["world"], results["algo"], results["seed"])
            if key in seen:
                warnings.warn(
                    f"report: skipping {path.parent}: the same world, algo and seed as {seen[key]}", stacklevel=2
                )
                continue
            seen[key] = path.parent
            runs.append(Run(path.parent, results))
    if not runs:
        raise UserInputError(f"report: no results.json under {', '.join(map(str, paths))}")
    return sorted(runs, key=run_order)


def run_order(run: Run) -> tuple[int, str, int]:
    """World (as ranked), algorithm, seed: the order runs.csv lists and a report resamples."""
    return world_rank(run.key[0]), run.key[1], run.results["seed"]


def _readable_results(path: Path) -> dict[str, Any] | None:
    """The file's results if they pass the schema (tb3rl.training.results_schema), else a warning naming it."""
    try:
        results = read_json(path)
    except UserInputError as error:  # a link, a fifo, too large, not JSON: the message names only the path
        warnings.warn(f"report: skipping: {error}", stacklevel=2)
        return None
    reason = results_problem(results)
    if reason is None:
        return results
    warnings.warn(f"report: skipping {path}: unreadable results ({reason})", stacklevel=2)
    return None


def _holds_no_links(folder: Path) -> bool:
    """True, or a warning naming the folder: what a report reads from a run (its CSV scalars, trajectories,
    config) is then never read through a link."""
    try:
        refuse_links(folder)
    except UnsafePathError as error:
        warnings.warn(f"report: skipping: {error}", stacklevel=2)
        return False
    return True


def world_groups(worlds: set[str]) -> list[tuple[str, list[str]]]:
    """Each world alone, then all of them together when there are several."""
    ordered = sorted(worlds, key=world_rank)
    return [(w, [w]) for w in ordered] + ([("all worlds", ordered)] if len(ordered) > 1 else [])


def along_training_sr(run: Run) -> float | None:
    """A run's mean test-protocol SR over its periodic evaluations (%), None without any."""
    periodic = run.results.get("periodic_eval")
    return 100 * float(np.mean([e["success_rate"] for e in periodic])) if periodic else None


Scores = dict[str, dict[tuple[str, str], list[float]]]  # "final" / "along" -> (world, algo) -> per-run SR (%)


def run_scores(runs: list[Run]) -> Scores:
    """Each run's final-network SR and its mean SR along training (where it has periodic evaluations)."""
    scores: Scores = {"final": defaultdict(list), "along": defaultdict(list)}
    for run in runs:
        scores["final"][run.key].append(100 * run.results["eval"]["success_rate"])
        along = along_training_sr(run)
        if along is not None:
            scores["along"][run.key].append(along)
    return scores


@dataclass(frozen=True)
class Section:
    """A part of the report: the Markdown it shows and the files written for it (its ``.md`` first),
    so the report joins the sections without reading any file back."""

    markdown: str
    files: tuple[Path, ...]

    def followed_by(self, line: str) -> Section:
        """The same section with one more Markdown line (a figure beside its table)."""
        return Section(f"{self.markdown}\n{line}\n", self.files)


def write_section(path: Path, markdown: str, *others: Path) -> Section:
    """Write ``markdown`` to ``path`` once; the section of it and ``others`` (files written beside it)."""
    path.write_text(markdown)
    return Section(markdown, (path, *others))
