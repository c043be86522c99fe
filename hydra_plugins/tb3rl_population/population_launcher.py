"""``hydra/launcher=population`` (tb3rl's default): group a sweep's jobs into population processes.

Hydra finds launchers only in the ``hydra_plugins`` namespace, hence this package beside ``tb3rl``
(no ``from __future__ import annotations``: Hydra imports plugins outside ``sys.modules``, where
string annotations of a dataclass cannot be resolved).
Each job still gets its own folder and log from Hydra's ``run_job`` (its saved config is written once the
job accepts the folder: ``tb3rl.training.run_folder.hydra_job_files``); the training of
jobs whose configs differ only in seed and DQN/DDQN happens in one ``tb3rl.population`` process,
``n_jobs`` of them side by side, or one submitit job each (``hydra/launcher=population_slurm``,
``population_submitit_local``: a cluster job per population, not per seed).
"""

import logging
import multiprocessing
import signal
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from hydra.core.utils import JobReturn, JobStatus, configure_log, filter_overrides, run_job, setup_globals
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, open_dict

log = logging.getLogger(__name__)


@dataclass
class PopulationLauncherConf:
    _target_: str = "hydra_plugins.tb3rl_population.population_launcher.PopulationLauncher"
    n_jobs: int = 2  # population processes side by side: this project's machines have 2 cores
    max_members: int = 32  # at most this many jobs in one population (more: several populations)
    max_jobs: int = 500  # a larger sweep is refused before Hydra plans it (tb3rl.cli.check_sweep_size)
    # None: populations run here. Else each runs as a submitit job: ``cluster`` (slurm, local, ...),
    # ``folder`` (its logs) and submitit's AutoExecutor parameters (timeout_min, cpus_per_task,
    # mem_gb, slurm_partition, ...), as hydra-submitit-launcher names them
    submitit: dict[str, Any] | None = None


# hydra-submitit-launcher's defaults for the log folder and time limit; two cores, as n_jobs assumes
SUBMITIT_DEFAULTS = {"folder": "${hydra.sweep.dir}/.submitit/%j", "timeout_min": 1440, "cpus_per_task": 2}


@dataclass
class PopulationSlurmConf(PopulationLauncherConf):
    submitit: dict[str, Any] | None = field(
        default_factory=lambda: {"cluster": "slurm", **SUBMITIT_DEFAULTS, "mem_gb": 16}
    )


@dataclass
class PopulationSubmititLocalConf(PopulationLauncherConf):
    submitit: dict[str, Any] | None = field(default_factory=lambda: {"cluster": "local", **SUBMITIT_DEFAULTS})


ConfigStore.instance().store(group="hydra/launcher", name="population", node=PopulationLauncherConf)
ConfigStore.instance().store(group="hydra/launcher", name="population_slurm", node=PopulationSlurmConf)
ConfigStore.instance().store(group="hydra/launcher", name="population_submitit_local", node=PopulationSubmititLocalConf)


def _job_config(cfg: DictConfig) -> tuple[DictConfig, dict[str, str]]:
    """The task function ``run_job`` calls for each job: its config with its folder, and the ``.hydra/``
    files to save once the population accepts that folder; nothing trains yet."""
    from tb3rl.training.run_folder import hydra_job_files

    files = hydra_job_files(cfg)
    with open_dict(cfg):
        cfg.run_dir = HydraConfig.get().runtime.output_dir
    return cfg, files


def _train_group(jobs: list[tuple[DictConfig, dict[str, str]]]) -> list[dict[str, Any]] | str:
    """One population, in whatever process runs it (a DictConfig pickles with its schema): its
    results, or a user's mistake as its one-line message (a string crosses any process boundary)."""
    from tb3rl.errors import UserInputError
    from tb3rl.training.curriculum import train_runs

    if multiprocessing.parent_process() is not None:  # a spawned population: SIGTERM stops it as Ctrl-C does
        signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        return train_runs([cfg for cfg, _ in jobs], [files for _, files in jobs])
    except UserInputError as error:
        return str(error)


def _budget(cfg: DictConfig) -> float:
    """A population's length for scheduling: its episode (or frame) budget."""
    return float((cfg.train.episodes or 0) * cfg.train.budget_scale or (cfg.train.frames or 0))


def _refuse_shared_folders(run_dirs: list[str]) -> None:
    """Two jobs of a sweep in one folder (``hydra.sweep.subdir`` without the job's number) would train into it
    in turn and keep the last: refused in one line before either trains."""
    seen: dict[str, int] = {}
    for number, run_dir in enumerate(run_dirs):
        if run_dir in seen:
            raise SystemExit(
                f"error: hydra.sweep.subdir: jobs {seen[run_dir]} and {number} share the folder '{run_dir}'; "
                "expected a subdir that differs per job (the default holds ${hydra.job.num})"
            )
        seen[run_dir] = number


def make_executor(parameters: dict[str, Any]) -> Any:
    """submitit's AutoExecutor for ``hydra.launcher.submitit`` (submitit comes with the cluster extra)."""
    try:
        import submitit
    except ImportError:
        missing = "error: hydra.launcher.submitit: submitit is not installed (pip install 'tb3rl[cluster]')"
        raise SystemExit(missing) from None
    parameters = dict(parameters)
    cluster, folder = parameters.pop("cluster", None), parameters.pop("folder")
    try:
        executor = submitit.AutoExecutor(folder=folder, cluster=cluster)
        executor.update_parameters(**parameters)
    except (ValueError, TypeError, NameError, RuntimeError) as error:  # unknown cluster or parameter; no Slurm
        raise SystemExit(f"error: hydra.launcher.submitit: {str(error).splitlines()[0]}") from None
    return executor


class PopulationLauncher(Launcher):
    def __init__(
        self, n_jobs: int = 2, max_members: int = 32, max_jobs: int = 500, submitit: dict[str, Any] | None = None
    ) -> None:
        """``max_jobs`` is checked before Hydra plans the sweep (``tb3rl.cli``), like the other counts."""
        if n_jobs < 1 or max_members < 1:
            raise ValueError(f"hydra.launcher: n_jobs and max_members must be >= 1, got {n_jobs}, {max_members}")
        self.n_jobs, self.max_members = n_jobs, max_members
        self.submitit = dict(submitit) if submitit is not None else None
        self.config: DictConfig | None = None
        self.task_function: TaskFunction | None = None
        self.hydra_context: HydraContext | None = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config, self.hydra_context, self.task_function = config, hydra_context, task_function

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        from tb3rl.population.trainer import population_key

        setup_globals()
        assert self.config is not None and self.hydra_context is not None and self.task_function is not None
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        Path(str(self.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)
        returns: list[JobReturn] = []
        groups: dict[str, list[int]] = {}
        for offset, overrides in enumerate(job_overrides):
            idx = initial_job_idx + offset
            log.info(f"\t#{idx} : {' '.join(filter_overrides(overrides))}")
            sweep_config = self.hydra_context.config_loader.load_sweep_config(self.config, list(overrides))
            with open_dict(sweep_config):
                sweep_config.hydra.job.id = idx
                sweep_config.hydra.job.num = idx
            ret = run_job(
                hydra_context=self.hydra_context,
                task_function=_job_config,
                config=sweep_config,
                job_dir_key="hydra.sweep.dir",
                job_subdir_key="hydra.sweep.subdir",
            )
            returns.append(ret)
            groups.setdefault(population_key(ret.return_value[0]), []).append(offset)
        _refuse_shared_folders([returns[i].return_value[0].run_dir for group in groups.values() for i in group])
        chunks = []
        for group in groups.values():
            size = self._population_size(returns[group[0]].return_value[0], len(group), len(job_overrides))
            chunks += [group[i : i + size] for i in range(0, len(group), size)]
        # the longest budgets first, so that side-by-side workers finish close together
        chunks.sort(key=lambda chunk: -_budget(returns[chunk[0]].return_value[0]))
        errors = self._train(chunks, returns)
        if errors:
            for message in errors:
                print(f"error: {message}", file=sys.stderr)
            raise SystemExit(1)
        return returns

    def _population_size(self, cfg: DictConfig, jobs: int, all_jobs: int) -> int:
        """``max_members``, or fewer where that many members' replays would not fit in this machine's
        memory beside the other populations running side by side (a cluster node checks its own)."""
        from tb3rl.population.memory import members_that_fit, replay_bytes_per_member, size_text
        from tb3rl.training.factories import resolve_device

        if self.submitit is not None:
            return self.max_members
        side_by_side = min(self.n_jobs, all_jobs)
        fit = members_that_fit(cfg, resolve_device(cfg.device), side_by_side)
        if fit is None or fit >= min(self.max_members, jobs):
            return self.max_members
        size = max(fit, 1)
        log.info(
            f"populations of at most {size}: a member's replay takes {size_text(replay_bytes_per_member(cfg))} "
            f"and {side_by_side} populations run side by side in this machine's free memory"
        )
        return size

    def _train(self, chunks: list[list[int]], returns: list[JobReturn]) -> list[str]:
        """Train every population (side by side where there are several); the one-line errors."""
        texts = [[returns[i].return_value for i in chunk] for chunk in chunks]
        for chunk in chunks:
            seeds = [returns[i].return_value[0].seed for i in chunk]
            jobs = [returns[i].hydra_cfg.hydra.job.num for i in chunk]
            log.info(f"population of {len(chunk)} (seeds {seeds}): jobs {jobs}")
        outcomes = self._run_populations(texts)
        errors: list[str] = []
        for chunk, outcome in zip(chunks, outcomes, strict=True):
            if isinstance(outcome, str):
                errors.append(outcome)
                for i in chunk:
                    returns[i].status, returns[i].return_value = JobStatus.FAILED, RuntimeError(outcome)
                continue
            for i, result in zip(chunk, outcome, strict=True):
                returns[i].return_value = result["success_rate"]  # what run.py's task returns, for sweepers
        return errors

    def _run_populations(self, texts: list[list[tuple[DictConfig, dict[str, str]]]]) -> list[Any]:
        """Each population's results or error message: here, side by side, or as submitit jobs."""
        if self.submitit is not None:
            return self._on_submitit(texts)
        if self.n_jobs == 1 or len(texts) <= 1:
            return [_train_group(text) for text in texts]
        with ProcessPoolExecutor(min(self.n_jobs, len(texts)), mp_context=get_context("spawn")) as pool:
            try:
                return list(pool.map(_train_group, texts))
            except (
                KeyboardInterrupt
            ):  # SIGTERM to each population (the pool has no public way), which notes where it stopped
                for process in pool._processes.values():
                    process.terminate()
                raise

    def _on_submitit(self, texts: list[list[tuple[DictConfig, dict[str, str]]]]) -> list[Any]:
        """One submitit job per population (hydra-submitit-launcher installs submitit)."""
        executor = make_executor(self.submitit)  # type: ignore[arg-type]
        jobs = [executor.submit(_train_group, text) for text in texts]
        for job, text in zip(jobs, texts, strict=True):
            log.info(f"submitit job {job.job_id}: population of {len(text)}")
        return [job.result() for job in jobs]
