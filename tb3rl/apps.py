"""The command-line programs: ``tb3rl-train``, ``tb3rl-evaluate``, ``tb3rl-export``, ``tb3rl-report``,
``tb3rl-summary`` (console scripts of an installed wheel) and ``launch/*.py`` in a checkout, which call these.

Hydra reads the configs from :func:`tb3rl.resources.conf_dir`, so an installed package needs no
checkout; run folders go under the current directory's ``outputs/`` as before.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from tb3rl.cli import interrupts_as_one_line, launch, one_line_errors
from tb3rl.errors import UserInputError
from tb3rl.numerics import pin_numerics
from tb3rl.resources import conf_dir


def _out_dir(cfg: DictConfig) -> Path:
    """``out_dir``, or Hydra's output directory for this job."""
    return Path(cfg.out_dir) if cfg.out_dir else Path(HydraConfig.get().runtime.output_dir)


def _save_job_config(cfg: DictConfig) -> None:
    """Hydra's output folder accepted (no links in it), then its ``.hydra/`` written (``output_subdir: null``)."""
    from tb3rl.files import refuse_links
    from tb3rl.training.run_folder import hydra_job_files, write_hydra_files

    folder = Path(HydraConfig.get().runtime.output_dir)
    refuse_links(folder)
    write_hydra_files(folder, hydra_job_files(cfg))


@one_line_errors
def _train_task(cfg: DictConfig) -> float:
    """Returns the test success rate, so Hydra sweepers can optimise it."""
    from tb3rl.training.job import train_job

    return train_job(cfg)["success_rate"]


@one_line_errors
def _evaluate_task(cfg: DictConfig) -> float:
    from tb3rl.training.evaluate import evaluate_checkpoint, evaluate_runs

    _save_job_config(cfg)
    if cfg.runs is not None:
        results = evaluate_runs(cfg)
        return sum(r["eval"]["success_rate"] for r in results) / len(results)
    return evaluate_checkpoint(cfg, _out_dir(cfg))["eval"]["success_rate"]


@one_line_errors
def _export_task(cfg: DictConfig) -> None:
    from tb3rl.export import export_policy

    _save_job_config(cfg)
    written = export_policy(Path(cfg.checkpoint), _out_dir(cfg), cfg.format)
    print(f"{cfg.format} policy -> {written['policy']} (metadata {written['metadata'].name})")


@one_line_errors
def _drive_task(cfg: DictConfig) -> None:
    from tb3rl.bridge.drive import run_drive
    from tb3rl.bridge.protocol import run_protocol

    _save_job_config(cfg)
    if cfg.protocol is None:
        run_drive(cfg, _out_dir(cfg))
        return
    summary = run_protocol(cfg, _out_dir(cfg))
    print(
        f"protocol over the wire in {summary['world']}: SR {100 * summary['success_rate']:.0f} %, "
        f"ET {summary['time_mean_all']:.2f} +- {summary['time_std_all']:.2f} s over {summary['trials']} trials"
    )


@one_line_errors
def _replay_task(cfg: DictConfig) -> None:
    from tb3rl.bridge.drive import replay as replay_bag

    _save_job_config(cfg)
    rows = replay_bag(cfg, _out_dir(cfg))
    print(f"{len(rows)} steps -> {_out_dir(cfg) / 'replay.csv'}")


@one_line_errors
def _sim_robot_task(cfg: DictConfig) -> None:
    from tb3rl.bridge.sim_robot import run_sim_robot
    from tb3rl.worlds import world_from_config

    _save_job_config(cfg)
    try:
        final = run_sim_robot(cfg, world_from_config(cfg.world), _out_dir(cfg))
    except KeyboardInterrupt:
        return
    print(f"sim robot stopped at {final['time']:.1f} s, pose {final['pose']}, touched: {final['touched']}")


def _hydra_program(task: Callable[[DictConfig], Any], config_name: str) -> None:
    """A Hydra program on conf/<config_name>.yaml: numerics pinned before torch loads, overrides checked first."""
    pin_numerics()
    launch(hydra.main(version_base="1.3", config_path=str(conf_dir()), config_name=config_name)(task), config_name)


def train() -> None:
    """``tb3rl-train algo=ddqn world=third seed=1..5 multirun``: train and evaluate (conf/config.yaml)."""
    with interrupts_as_one_line():
        _hydra_program(_train_task, "config")


def evaluate() -> None:
    """``tb3rl-evaluate checkpoint=<run>/checkpoint.pt world=third`` (conf/evaluate.yaml)."""
    _hydra_program(_evaluate_task, "evaluate")


def export() -> None:
    """``tb3rl-export checkpoint=<run>/checkpoint.pt format=onnx`` (conf/export.yaml)."""
    _hydra_program(_export_task, "export")


def report() -> None:
    """``tb3rl-report <sweep folder> [...] [--out DIR] [--baseline <run folders or runs.csv> ...]``."""
    pin_numerics()
    from tb3rl.analysis.report import write_report

    parser = argparse.ArgumentParser(description="Table 1 and Figures 4-5 from run folders.")
    parser.add_argument("folders", nargs="+", type=Path, help="sweep folders or run folders (searched recursively)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: <first folder>/report)")
    parser.add_argument(
        "--baseline", type=Path, nargs="+", default=None, help="other run folders or a runs.csv: compare each cell"
    )
    args = parser.parse_args()
    out = args.out or args.folders[0] / "report"
    try:
        result = write_report(args.folders, out, args.baseline)
    except UserInputError as error:
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    print(f"{result['runs']} runs -> {out}")
    print((out / "table1.md").read_text())
    print("\n".join(result["statements"]))
    if result["comparison"]:
        print(result["comparison"])


def summary() -> None:
    """``tb3rl-summary --set NAME REPORT [REPORT ...] [--set ...] --out DIR``: every set's Table 1 SR and
    P(DDQN > DQN) and every other algorithm's P(> DQN), P(> DDQN), per world and over worlds, from runs.csv."""
    pin_numerics()
    parser = argparse.ArgumentParser(description="Published run sets side by side, from their runs.csv.")
    parser.add_argument(
        "--set",
        dest="sets",
        nargs="+",
        action="append",
        required=True,
        metavar="NAME REPORT",
        help="a set's name, then its report folders (or runs.csv files); repeat for each set",
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder (summary.md, summary.csv)")
    args = parser.parse_args()
    named: dict[str, list[Path]] = {}
    for name, *paths in args.sets:
        if not paths or name in named:
            why = "needs at least one report after its name" if not paths else "is given twice"
            parser.error(f"--set {name} {why}")
        named[name] = [Path(p) for p in paths]
    from tb3rl.analysis.summary import write_summary  # after parsing: a usage error needs no statistics stack

    try:
        result = write_summary(named, args.out)
    except UserInputError as error:
        print(f"error: {error}", file=sys.stderr)
        raise SystemExit(2) from None
    print(result["text"])


def drive() -> None:
    """``tb3rl-drive checkpoint=<run>/checkpoint.pt goal=[x,y]`` (conf/drive.yaml): a policy on a robot over ROS 2."""
    _hydra_program(_drive_task, "drive")


def replay() -> None:
    """``tb3rl-replay bag=<rosbag2 folder> checkpoint=...`` (conf/replay.yaml): the policy over a bag, open loop."""
    _hydra_program(_replay_task, "replay")


def sim_robot() -> None:
    """``tb3rl-sim-robot world=first`` (conf/sim_robot.yaml): a simulated TurtleBot3 on the ROS 2 wire."""
    _hydra_program(_sim_robot_task, "sim_robot")
