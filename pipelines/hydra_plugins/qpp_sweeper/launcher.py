"""``hydra/launcher=joblib`` as qpp runs it: Hydra's joblib launcher, whose workers outlive their sweep.

`QppLauncher` is a `JoblibLauncher` (the same config keys, registered under the same name by
`pipelines.cli.register_configs`). With ``n_jobs`` 1 it runs the jobs one after the other in the launching process,
as joblib does; with more, on this process's pool of workers (`qpp.sweep.pool`), which differs from joblib's in
three ways, each measured by ``benchmarks/parallel.py``:

* the pool is kept after the sweep, so the next sweep of the same process (`pipelines.reproduce`) finds its
  workers with their imports done;
* its workers start while the launching process still checks the sweep (`QppLauncher.setup`), and import what a
  job needs then (`qpp.run.warm_worker`);
* what every job of a sweep shares (Hydra's context, config and global state) reaches each worker once a sweep,
  not once a job (~10 ms a job).

Each job then runs as Hydra's ``run_job`` runs it, with the same files, logging, callbacks and working
directory, less two copies of the config nobody reads (`run_job`: ~15 ms a job; tests/test_launcher.py compares
the two). Any other joblib key set away from its default hands the sweep to Hydra's own joblib launch, unchanged.
"""

# No `from __future__ import annotations`: Hydra's plugin scan runs this module outside sys.modules, where
# dataclasses cannot resolve a string annotation (an installed, not editable, qpp is scanned).
import copy
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from hydra.core.utils import JobReturn, JobStatus, configure_log, filter_overrides, setup_globals
from hydra_plugins.hydra_joblib_launcher.config import JobLibLauncherConf
from hydra_plugins.hydra_joblib_launcher.joblib_launcher import JoblibLauncher
from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from hydra_plugins.qpp_sweeper._hydra_private import flush_loggers, save_config

__all__ = ["QppLauncher", "QppLauncherConf", "execute_job", "run_job"]

log = logging.getLogger(__name__)


@dataclass
class QppLauncherConf(JobLibLauncherConf):
    """Hydra's joblib launcher's keys (``n_jobs``: workers, -1 all cores), for `QppLauncher`."""

    _target_: str = "hydra_plugins.qpp_sweeper.launcher.QppLauncher"


_DEFAULTS = {f.name: f.default for f in fields(JobLibLauncherConf) if f.name != "_target_"}


class QppLauncher(JoblibLauncher):
    """`JoblibLauncher` on a pool of workers kept across the sweeps of a process (see the module doc)."""

    def _workers(self) -> int:
        n = int(self.joblib.get("n_jobs", -1))
        cores = os.cpu_count() or 1
        return max(cores + 1 + n, 1) if n < 0 else n

    def _hydras_own(self) -> bool:
        """Whether a joblib key other than n_jobs is set away from its default (then Hydra's joblib launch runs)."""
        return any(self.joblib.get(k, v) != v for k, v in _DEFAULTS.items() if k != "n_jobs")

    def setup(self, *, hydra_context: Any, task_function: Any, config: DictConfig) -> None:
        super().setup(hydra_context=hydra_context, task_function=task_function, config=config)
        if self._workers() > 1 and not self._hydras_own():
            from qpp.run import warm_worker
            from qpp.sweep import pool

            pool.start(self._workers(), warm_worker)  # workers import while the sweeper checks the jobs

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        if self._hydras_own():
            return super().launch(job_overrides, initial_job_idx)
        from qpp.sweep import pool

        setup_globals()
        assert self.config is not None and self.hydra_context is not None and self.task_function is not None
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        n = self._workers()
        log.info(f"qpp's joblib launcher: {len(job_overrides)} jobs on {n} worker{'s' if n > 1 else ''}, "
                 f"sweep output dir: {sweep_dir}")
        for idx, overrides in enumerate(job_overrides):
            log.info("\t#{} : {}".format(initial_job_idx + idx, " ".join(filter_overrides(overrides))))
        jobs = [(initial_job_idx + idx, list(overrides)) for idx, overrides in enumerate(job_overrides)]
        from qpp.sweep.prefilter import job_returns

        done = job_returns(self.config, jobs, sweep_dir)  # a resumed sweep's finished jobs
        todo = [job for job in jobs if job[0] not in done]
        if n == 1 or not todo:
            state = (self.hydra_context, self.config, self.task_function)
            ran = [execute_job(state, idx, overrides) for idx, overrides in todo]
        else:
            from hydra.core.singleton import Singleton

            from qpp.run import warm_worker

            shared = pool.pack((self.hydra_context, self.config, self.task_function, Singleton.get_state()))
            ran = pool.run(n, _worker_job, shared, todo, load=_load, warm=warm_worker)
        returns = dict(zip((idx for idx, _ in todo), ran))
        return [returns[idx] if idx in returns else done[idx] for idx, _ in jobs]


def _load(value: tuple) -> None:
    """In a worker, once a sweep: Hydra's global state as the launching process had it, and a fresh config cache."""
    from hydra.core.singleton import Singleton

    from hydra_plugins.qpp_sweeper import forget_composed

    setup_globals()
    Singleton.set_state(value[3])
    forget_composed()


def _worker_job(value: tuple, idx: int, overrides: list[str]) -> JobReturn:
    ret = execute_job(value[:3], idx, overrides)
    ret.cfg = ret.hydra_cfg = None  # not sent back: nothing in the launching process reads them
    return ret


def execute_job(state: tuple, idx: int, overrides: list[str]) -> JobReturn:
    """Job `idx` of the sweep (`state`: Hydra's context, the sweep's config, the task function), as Hydra's joblib
    launcher runs it: its config composed, its number and id set, then `run_job`."""
    hydra_context, config, task_function = state
    sweep_config = hydra_context.config_loader.load_sweep_config(config, list(overrides))
    with open_dict(sweep_config):
        sweep_config.hydra.job.id = f"{sweep_config.hydra.job.name}_{idx}"
        sweep_config.hydra.job.num = idx
    return run_job(hydra_context, task_function, sweep_config)


def run_job(hydra_context: Any, task_function: Any, config: DictConfig, job_dir_key: str = "hydra.sweep.dir",
            job_subdir_key: str = "hydra.sweep.subdir") -> JobReturn:
    """Hydra's ``hydra.core.utils.run_job`` for a config that is this job's alone (composed for it): the same job
    folder, ``.hydra/`` files, job logging, callbacks, environment and working directory, and the same
    `JobReturn`. Hydra copies the config twice more, once without its hydra node (for the task) and the Hydra config
    once (for the returned value), and sets the Hydra config twice; here the task's copy leaves the hydra node
    out, the Hydra config is set once and completed with the job's output folder, and the returned value holds it.
    """
    from hydra.core.hydra_config import HydraConfig
    from hydra.core.utils import JobRuntime, env_override

    callbacks = hydra_context.callbacks
    old_cwd = os.getcwd()
    hydra_config = HydraConfig.instance()
    orig_hydra_cfg = hydra_config.cfg
    hydra_config.set_config(config)  # the job folder's keys may use ${hydra:...}
    output_dir = str(OmegaConf.select(config, job_dir_key))
    if job_subdir_key is not None:
        output_dir = os.path.join(output_dir, str(OmegaConf.select(config, job_subdir_key)))
    for cfg in (config, hydra_config.cfg):  # what Hydra's second set_config would copy over
        with read_write(cfg.hydra.runtime), open_dict(cfg.hydra.runtime):
            cfg.hydra.runtime.output_dir = os.path.abspath(output_dir)
    _chdir = None
    try:
        ret = JobReturn()
        hydra_node = config._get_node("hydra")
        task_cfg = copy.deepcopy(config, memo={id(hydra_node): hydra_node})  # the hydra node is dropped, not copied
        hydra_node._set_parent(config)  # the copy took it as its child for a moment
        with read_write(task_cfg), open_dict(task_cfg):
            del task_cfg["hydra"]
        ret.cfg = task_cfg
        hydra_cfg = hydra_config.cfg
        ret.hydra_cfg = hydra_cfg
        overrides = OmegaConf.to_container(config.hydra.overrides.task)
        assert isinstance(overrides, list)
        ret.overrides = overrides
        Path(output_dir).mkdir(parents=True, exist_ok=True)
        _chdir = bool(hydra_cfg.hydra.job.chdir)  # None is False from version_base 1.2 on (qpp's is 1.3)
        if _chdir:
            os.chdir(output_dir)
            ret.working_dir = output_dir
        else:
            ret.working_dir = os.getcwd()
        configure_log(config.hydra.job_logging, config.hydra.verbose)
        if config.hydra.output_subdir is not None:
            hydra_output = Path(config.hydra.runtime.output_dir) / Path(config.hydra.output_subdir)
            save_config(task_cfg, "config.yaml", hydra_output)
            save_config(hydra_cfg, "hydra.yaml", hydra_output)
            save_config(config.hydra.overrides.task, "overrides.yaml", hydra_output)
        with env_override(hydra_cfg.hydra.job.env_set):
            callbacks.on_job_start(config=config, task_function=task_function)
            try:
                ret.return_value = task_function(task_cfg)
                ret.status = JobStatus.COMPLETED
            except Exception as e:  # noqa: BLE001 - as Hydra's run_job: the job's outcome, not the launcher's
                ret.return_value = e
                ret.status = JobStatus.FAILED
        ret.task_name = JobRuntime.instance().get("name")
        flush_loggers()
        callbacks.on_job_end(config=config, job_return=ret)
        return ret
    finally:
        hydra_config.cfg = orig_hydra_cfg
        if _chdir:
            os.chdir(old_cwd)
