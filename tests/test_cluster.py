"""Sweeps through submitit (the cluster path, run locally): same numbers, one cluster job per
population, and a job's mistake as one line."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from .test_pipeline import run_launcher

TINY_SWEEP = ["multirun", "train.episodes=2", "eval.trials_per_goal=1", "train.progress=false"]


def _stray_results(sweep: Path) -> None:
    """A folder the first job will refuse: results without a checkpoint (a copied run)."""
    job = sweep / "0_eval.trials_per_goal=1,seed=1,train.episodes=2"  # train.progress is not in names
    job.mkdir(parents=True)
    (job / "results.json").write_text("{}")


# Hydra's own submitit launcher in the slow suite: the same one-line path in launch(), a job a seed
@pytest.mark.parametrize(
    "launcher", [pytest.param("submitit_local", marks=pytest.mark.slow), "population_submitit_local"]
)
def test_a_jobs_mistake_under_submitit_is_one_line(launcher: str, tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    _stray_results(sweep)
    result = run_launcher([f"hydra/launcher={launcher}", "seed=1", *TINY_SWEEP, f"hydra.sweep.dir={sweep}"], tmp_path)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("error: run folder ") and "holds results.json but no checkpoint" in last


@pytest.mark.slow
def test_a_population_as_one_submitit_job_gives_the_same_runs(tmp_path: Path) -> None:
    local, cluster = tmp_path / "local", tmp_path / "cluster"
    assert run_launcher(["seed=1,2", *TINY_SWEEP, f"hydra.sweep.dir={local}"], tmp_path).returncode == 0
    launcher = "hydra/launcher=population_submitit_local"
    ran = run_launcher([launcher, "seed=1,2", *TINY_SWEEP, f"hydra.sweep.dir={cluster}"], tmp_path)
    assert ran.returncode == 0, ran.stderr
    assert len([p for p in (cluster / ".submitit").iterdir() if p.name != "%j"]) == 1  # one job, two members
    for job in sorted(p.name for p in local.iterdir() if p.is_dir()):
        assert (local / job / "results.json").read_bytes() == (cluster / job / "results.json").read_bytes()


def test_population_slurm_passes_its_parameters_to_submitits_slurm_executor(tmp_path: Path, monkeypatch) -> None:
    from hydra_plugins.tb3rl_population.population_launcher import PopulationSlurmConf, make_executor

    (tmp_path / "srun").write_text("#!/bin/sh\nexit 0\n")  # submitit looks for srun to detect Slurm
    (tmp_path / "srun").chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}:{os.environ['PATH']}")
    parameters = PopulationSlurmConf().submitit | {"folder": str(tmp_path / "logs"), "slurm_partition": "cpu"}
    executor = make_executor(parameters)
    assert type(executor._executor).__name__ == "SlurmExecutor"
    assert executor._executor.parameters == {"time": 1440, "cpus_per_task": 2, "mem": "16GB", "partition": "cpu"}


@pytest.mark.slow
def test_an_optuna_sweep_from_the_command_line_runs_its_trials(tmp_path: Path) -> None:
    import yaml

    sweep = tmp_path / "optuna"
    args = ["hydra/sweeper=optuna", "hydra.sweeper.n_trials=2", "optim.lr=interval(1e-4,1e-3)", *TINY_SWEEP]
    ran = run_launcher([*args, f"hydra.sweep.dir={sweep}"], tmp_path)
    assert ran.returncode == 0, ran.stderr[-2000:]
    trials = sorted(p.parent for p in sweep.glob("*/results.json"))
    rates = {yaml.safe_load((t / ".hydra" / "config.yaml").read_text())["optim"]["lr"] for t in trials}
    assert len(trials) == 2 and len(rates) == 2 and all(1e-4 <= r <= 1e-3 for r in rates)
    assert (sweep / "optimization_results.yaml").is_file()


def test_a_bad_submitit_parameter_is_one_line(tmp_path: Path, monkeypatch) -> None:
    from hydra_plugins.tb3rl_population.population_launcher import PopulationSlurmConf, make_executor

    (tmp_path / "srun").write_text("#!/bin/sh\nexit 0\n")
    (tmp_path / "srun").chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}:{os.environ['PATH']}")
    parameters = PopulationSlurmConf().submitit | {"folder": str(tmp_path / "logs"), "slurm_bogus": 1}
    with pytest.raises(SystemExit, match=r"^error: hydra.launcher.submitit: Unknown argument 'bogus'"):
        make_executor(parameters)
