"""Command-line handling shared by the launchers, on top of Hydra.

* ``seed=1..5`` is an inclusive integer range (Hydra's ``range(1,6)``), a bare ``multirun``
  word means ``--multirun`` and ``world=<path>.yaml`` means ``world=file world.path=<absolute path>``
  (Hydra finds group options by name only); everything else passes through to Hydra untouched.
* Overrides are composed once before Hydra runs, so a typo or an unknown option is reported
  as one line naming it, with exit status 2, before any job starts.
* A :class:`~tb3rl.errors.UserInputError` raised by a job becomes a one-line error too, also from
  a job that Hydra's submitit launcher ran elsewhere (the job returns it, the launcher prints it).
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

from tb3rl.errors import UserInputError

_RANGE = re.compile(r"^(?P<key>[^=\s]+)=(?P<low>-?\d+)\.\.(?P<high>-?\d+)$")
_WORLD_FILE = re.compile(r"^world=(?P<path>[^,]+\.ya?ml)$")
_NOISE = ("full_key:", "reference_type", "object_type", "Config search path", "provider=", "Set the environment")

F = TypeVar("F", bound=Callable[..., Any])


def rewrite_argv(argv: Sequence[str]) -> list[str]:
    """Apply the shorthands; ``--multirun`` goes first, since argparse stops at a flag."""
    rewritten = []
    multirun = False
    for arg in argv:
        match = _RANGE.match(arg)
        world_file = _WORLD_FILE.match(arg)
        if arg == "multirun":
            multirun = True
        elif world_file:
            rewritten += ["world=file", f"world.path={Path(world_file['path']).expanduser().resolve()}"]
        elif match:
            low, high = int(match["low"]), int(match["high"])
            if high < low:
                raise SystemExit(f"error: '{arg}': the range {low}..{high} is empty (expected low <= high)")
            rewritten.append(f"{match['key']}=range({low},{high + 1})")
        else:
            rewritten.append(arg)
    return ["--multirun", *rewritten] if multirun else rewritten


def _one_line(error: BaseException) -> str:
    parts: list[str] = []
    current: BaseException | None = error
    while current is not None:
        for line in str(current).splitlines():
            line = line.strip()
            if line and not line.startswith(_NOISE) and line not in parts:
                parts.append(line)
        current = current.__cause__
    return " ".join(parts)


def _unparsable(candidates: Sequence[str]) -> str | None:
    """The first override Hydra's grammar refuses on its own, named, with the usual cause: a run folder's
    name (``algo=ppo,seed=1``) or another value holding ``=``, spaces or brackets must be quoted."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    for arg in candidates:
        try:
            parser.parse_overrides([arg])
        except Exception:  # Hydra's parser raises many types; all are this override's
            key, value = arg.split("=", 1)
            return (
                f"'{arg}': Hydra cannot parse this override (expected a value, a sweep a,b or a list [a,b]; "
                f"a value holding '=', ',', spaces or brackets needs quotes, as in \"{key}='{value}'\")"
            )
    return None


def composition_error(config_dir: str, config_name: str, argv: Sequence[str]) -> str | None:
    """Compose the config with the task overrides (first value of each sweep); the error, if any."""
    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from omegaconf import open_dict

    from tb3rl.config import register_configs

    register_configs()  # the schemas the configs list first (idempotent)

    # every override, hydra's too; ${hydra:...} resolves only inside a job, which checks it then
    candidates = [arg for arg in argv if "=" in arg and not arg.startswith("-") and "${hydra:" not in arg]
    try:
        parsed = OverridesParser.create().parse_overrides(candidates)
        _check_world_files(config_dir, parsed)
    except UserInputError as error:
        return str(error)
    except Exception as error:  # Hydra's parser raises many types; all are the user's override
        return _unparsable(candidates) or _one_line(error)
    try:
        with initialize_config_dir(config_dir=config_dir, version_base="1.3"):
            cfg = compose(config_name=config_name, overrides=_first_values(parsed), return_hydra_config=True)
        with open_dict(cfg):
            hydra_node = cfg.pop("hydra")
        _resolve_interpolations(cfg)
    except Exception as error:  # Hydra and OmegaConf raise many types; all are the user's override
        return _one_line(error)
    try:
        check_launcher(hydra_node.launcher)
        if "--multirun" in argv:
            check_sweep_size(parsed, hydra_node.launcher)
        check_config(cfg, config_name)
    except UserInputError as error:
        return str(error)
    return None


def _first_values(parsed: Sequence[Any]) -> list[str]:
    """The overrides with each sweep at its first value; an ``interval(...)`` is a sweeper's search space
    (Optuna), left to Hydra to check."""
    overrides = []
    for override in parsed:
        if not override.is_sweep_override():
            overrides.append(override.input_line or "")
        elif _enumerable(override):
            overrides.append(f"{override.get_key_element()}={next(iter(override.sweep_string_iterator()))}")
    return overrides


def _resolve_interpolations(cfg: Any) -> None:
    """Every ``${...}`` of the job's config resolved now, as the job would (``seed=${oc.env:HOME}``), with
    the resolved value left out of the error."""
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    try:
        OmegaConf.to_container(cfg, resolve=True)
    except OmegaConfBaseException as error:
        key = getattr(error, "full_key", None) or "an override"
        reason = re.sub(r"Value '.*' of type", "a value of type", str(error).splitlines()[0])
        raise UserInputError(f"{key}: {reason}") from None


def check_launcher(launcher: Any) -> None:
    """The population launcher's counts, checked here: Hydra builds the launcher only after planning."""
    if not str(launcher.get("_target_", "")).endswith("PopulationLauncher"):
        return
    for key in ("n_jobs", "max_members", "max_jobs"):
        value = launcher.get(key)
        if value is not None and value < 1:
            raise UserInputError(f"hydra.launcher.{key}: expected an integer >= 1, got {value}")


def sweep_jobs(parsed: Sequence[Any]) -> int:
    """How many jobs a multirun's enumerable sweeps make (Hydra's basic sweeper takes their product)."""
    jobs = 1
    for override in parsed:
        if override.is_sweep_override() and _enumerable(override):
            jobs *= sum(1 for _ in override.sweep_string_iterator())
    return jobs


def check_sweep_size(parsed: Sequence[Any], launcher: Any) -> None:
    """A sweep past the launcher's ``max_jobs`` refused before Hydra plans it (its configs are composed
    one by one, silently, before the first job trains); a large one announced."""
    jobs, limit = sweep_jobs(parsed), launcher.get("max_jobs")
    if limit is not None and jobs > limit:
        raise UserInputError(
            f"the sweep has {jobs} jobs, more than hydra.launcher.max_jobs={limit}; "
            f"pass hydra.launcher.max_jobs={jobs} to plan them all (Hydra composes each job's config first)"
        )
    if jobs > LARGE_SWEEP:
        print(f"planning {jobs} jobs: Hydra composes each job's config before the first one trains", file=sys.stderr)


LARGE_SWEEP = 64


def _enumerable(override: Any) -> bool:
    """A plain value, a choice or a range sweep; not an interval, which only a sweeper can sample."""
    return not override.is_sweep_override() or override.is_choice_sweep() or override.is_range_sweep()


def _check_world_files(config_dir: str, parsed: Sequence[Any]) -> None:
    """The world files a run would load, checked before Hydra reads them (an alias bomb hangs its loader)."""
    from tb3rl.worlds import check_world_file

    roots = [Path(config_dir)]
    names: list[str] = []
    for override in parsed:
        key = override.get_key_element()
        if not _enumerable(override):
            continue
        values = list(override.sweep_string_iterator()) if override.is_sweep_override() else [override.value()]
        if key == "hydra.searchpath":
            for entries in values:
                for entry in entries if isinstance(entries, list) else [entries]:
                    if str(entry).startswith("file://"):
                        roots.append(Path(str(entry)[len("file://") :]))
        elif key in ("world", "+world"):
            names += [str(v) for v in values]
    for root in roots:
        for name in names:
            path = root / "world" / f"{name}.yaml"
            if path.is_file():
                check_world_file(path)


def check_config(cfg: Any, config_name: str) -> None:
    """The schema's value ranges and the world, at compose time (before any job starts)."""
    from tb3rl.config import EvaluateConfig, check_run_config
    from tb3rl.ranges import check_ranges
    from tb3rl.worlds import world_from_config

    if config_name == "config":
        check_run_config(cfg)
    elif config_name == "evaluate":
        check_ranges(cfg, EvaluateConfig)
    elif config_name in BRIDGE_SCHEMAS:
        from tb3rl.bridge import config as bridge

        check_ranges(cfg, getattr(bridge, BRIDGE_SCHEMAS[config_name]))
    if cfg.get("world") is not None:
        world_from_config(cfg.world)  # a world file's mistakes (and a missing file) before anything runs


BRIDGE_SCHEMAS = {"drive": "DriveConfig", "replay": "ReplayConfig", "sim_robot": "SimRobotConfig"}
_OUTPUT_KEYS = ("hydra.run.dir", "hydra.sweep.dir", "run_dir", "out_dir")


def output_folder_error(argv: Sequence[str]) -> str | None:
    """A folder typed for output that cannot be one (a file, under a file, read-only), or that holds
    a link or device where Hydra and tb3rl would write: checked before Hydra writes anything there."""
    from tb3rl.files import UnsafePathError, refuse_links

    for arg in argv:
        key, _, value = arg.partition("=")
        if key.lstrip("+") not in _OUTPUT_KEYS or not value or "${" in value:
            continue
        folder = Path(value).expanduser()
        existing = next(p for p in (folder, *folder.parents) if os.path.lexists(p))
        if not existing.is_dir():
            return f"{key}: '{value}' is {'a file' if existing == folder else 'under a file'}; expected a folder"
        if not os.access(existing, os.W_OK | os.X_OK):
            return f"{key}: '{value}' cannot be written (no permission on '{existing}'); expected a writable folder"
        try:
            refuse_links(folder)
        except UnsafePathError as error:
            return str(error)
    return None


def one_line_errors(function: F) -> F:
    """Turn a user's mistake found inside a job into ``error: <message>`` and a non-zero exit."""

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return function(*args, **kwargs)
        except UserInputError as error:
            if "SUBMITIT_EXECUTOR" in os.environ:  # a submitit job: the error travels back to launch()
                raise
            raise SystemExit(f"error: {error}") from None

    return wrapper  # type: ignore[return-value]


INTERRUPTED = (
    "interrupted: every run keeps its last checkpoint (its run.log says where it stopped); "
    "the same command with resume=true continues them"
)


@contextlib.contextmanager
def interrupts_as_one_line() -> Iterator[None]:
    """Ctrl-C, or SIGTERM (what a cluster sends), ends a training program with one line and status 130;
    the trainers note in each run's log where it stopped (a spawned population installs its own handler)."""

    def terminate(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    except KeyboardInterrupt:
        print(INTERRUPTED, file=sys.stderr)
        raise SystemExit(130) from None
    finally:
        signal.signal(signal.SIGTERM, previous)


def launch(hydra_main: Callable[[], Any], config_name: str) -> None:
    """Entry point of a launcher: rewrite argv, check the overrides, then hand over to Hydra."""
    from tb3rl.config import CONF_DIR, register_configs

    argv = rewrite_argv(sys.argv[1:])
    register_configs()
    problem = output_folder_error(argv) or composition_error(str(CONF_DIR), config_name, argv)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        raise SystemExit(2)
    sys.argv = [sys.argv[0], *argv]
    if not any(arg.startswith("hydra/launcher=submitit") for arg in argv):
        hydra_main()
        return
    # Hydra prints a remote job's failure as a traceback; let the job's error through to print one line
    os.environ.setdefault("HYDRA_FULL_ERROR", "1")
    try:
        hydra_main()
    except UserInputError as error:
        raise SystemExit(f"error: {error}") from None
