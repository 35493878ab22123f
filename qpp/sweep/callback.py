"""The Hydra callback of every qpp run and sweep (conf/hydra/callbacks/qpp.yaml), and the sweep summary."""

from __future__ import annotations

import logging
import os
import shutil
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig
from omegaconf.errors import OmegaConfBaseException

from qpp import tracking, variant
from qpp.tracking import lease
from qpp.config import ConfigError
from qpp.console import error_text, say
from qpp.errors import QppError
from qpp.run import check_artifact_root, check_writable, open_experiment, prepare, progress_enabled, warm_kernels
from qpp.sweep.markers import count_outcomes, marker_dir, read_markers
from qpp.sweep.overrides import check_launcher, check_maps_dir, check_sweep_names, check_sweep_size, count_jobs
from qpp.sweep.progress import SWEEP

log = logging.getLogger("qpp.train")


class SweepCallback(Callback):
    """Hydra callback (conf/hydra/callbacks/qpp.yaml): the work done once per run or sweep, before any job.

    A single run is checked and prepared here, before Hydra makes its folder, and its job reuses that
    (`SWEEP.prepared`): its config is checked and its experiment opened once. A sweep's MLflow schema and
    experiment are created here (so parallel jobs never race on them), the numba kernels compiled once if
    their cache is cold (so workers only read it); then a progress line, and at the end the sweep summary,
    recorded for the exit status. Stateless: Hydra pickles it to the workers.
    """

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        """Before Hydra makes the run folder: a bad config, map, name, output folder or store is one line, exit 2."""
        try:
            check_maps_dir(config, multirun=False)
            job = without_hydra(config)
            plan = prepare(job, hydra=config.hydra)  # names first: hydra.run.dir is made of them
            open_experiment(plan)
            SWEEP.folder = check_writable(str(config.hydra.run.dir), "output folder (hydra.run.dir)")
            SWEEP.prepared = (job, plan)
        except QppError as e:
            # Hydra turns a callback's Exception into a warning; SystemExit stops before the run folder is made
            say(f"error: {error_text(e)}")
            raise SystemExit(e.exit_code) from None

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = SWEEP.folder = Path(str(config.hydra.sweep.dir)).absolute()
        try:
            check_sweep_size(config)  # before the sweeper lists every job
            check_launcher(config)
            check_sweep_names(config)  # before any folder is made of them
            check_maps_dir(config, multirun=True)
            target = _target(config)
            uri, name = SWEEP.store = target.uri, target.experiment
            if target.db is not None and target.db.exists():
                tracking.check_store(uri)  # corrupt, half-created or another MLflow's: refused once, here
            known = tracking.known_experiment(uri, name)  # ~ms; MLflow's imports cost ~1.6 s before any job
            if known is not None:
                experiment_id, location = known
                check_artifact_root(None, experiment_id, location)
                warning = tracking.foreign_artifacts(uri, name, location)
                if warning:
                    say(f"warning: {warning}")
            else:
                experiment_id = tracking.open_experiment(target)  # its jobs in this process reuse it, and the location
                client = tracking.client(uri)
                check_artifact_root(client, experiment_id,
                                    tracking.experiment_artifact_location(target, experiment_id, client))
            shutil.rmtree(marker_dir(sweep_dir), ignore_errors=True)
            check_writable(marker_dir(sweep_dir), "sweep folder (hydra.sweep.dir)")
        except QppError as e:
            # Hydra turns a callback's Exception into a warning; SystemExit stops the sweep before any job
            say(f"error: {error_text(e)}")
            raise SystemExit(e.exit_code) from None
        from qpp.learn import kernels_cached

        if not kernels_cached():
            warm_kernels()  # compile here once, so that parallel workers only load the cache
        SWEEP.config = config
        warning = variant.sweep_warning(name, list(config.hydra.overrides.task), config.hydra.sweeper.get("params"))
        if warning:
            say(warning)
        total = count_jobs(config)
        say(f"qpp sweep: {total if total is not None else '?'} jobs into MLflow experiment '{name}' "
            f"(id {experiment_id}) at {uri}; sweep dir {sweep_dir}")
        SWEEP.start(sweep_dir, total, progress_enabled())

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        scrub_files(Path(str(config.hydra.sweep.dir)), ("multirun.yaml",))
        summarize_sweep(config)

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        """In the job's process, after Hydra saved the job's config: user info of URIs out of Hydra's files."""
        if config.hydra.output_subdir is not None:
            scrub_files(Path(str(config.hydra.runtime.output_dir)) / str(config.hydra.output_subdir),
                        ("config.yaml", "hydra.yaml", "overrides.yaml"))
        if config.hydra.mode == RunMode.MULTIRUN:
            scrub_files(Path(str(config.hydra.sweep.dir)), ("multirun.yaml",))


def _target(config: DictConfig) -> tracking.Target:
    """Where the runs of `config` go (`qpp.tracking.target`: the tracking URI resolved, the experiment)."""
    try:
        return tracking.target(config)
    except OmegaConfBaseException as e:
        raise ConfigError(error_text(e)) from None


def reap_sweep(config: DictConfig, patience: float = 10.0) -> None:
    """After an interrupted sweep: its runs left RUNNING by workers that died with it (joblib kills its workers
    on Ctrl-C) end KILLED; waits up to `patience` seconds for this process's workers to go."""
    try:
        target = None if SWEEP.store else _target(config)
        uri, name = SWEEP.store or (target.uri, target.experiment)
        known = tracking.known_experiment(uri, name)
        c = tracking.client(uri)
        experiment_id = known[0] if known else c.get_experiment_by_name(name).experiment_id
        deadline = time.monotonic() + patience
        while True:
            running = c.search_runs([experiment_id], filter_string="attributes.status = 'RUNNING'", max_results=1000)
            _, alive = lease.reap(c, running, "interrupted (the sweep was interrupted and its worker ended)", False)
            mine = [r for r in alive if lease.child_of(r.data.tags, os.getpid())]
            if not mine or time.monotonic() > deadline:
                return
            time.sleep(0.2)
    except Exception as e:  # noqa: BLE001 - never mask the interruption; the next start marks them
        log.warning("could not mark the interrupted sweep's runs KILLED: %s", error_text(e))


def scrub_files(folder: Path, names: Sequence[str]) -> None:
    """Rewrite the files `names` of `folder` that hold a URI's user info without it (`tracking.scrub`)."""
    for name in names:
        path = folder / name
        try:
            text = path.read_text()
            clean = tracking.scrub(text)
            if clean != text:
                path.write_text(clean)
        except OSError:
            continue  # absent, or a full folder: Hydra itself reports that one


def without_hydra(config: DictConfig) -> DictConfig:
    """The job's config as the task function gets it (a callback's config also holds the hydra node)."""
    from omegaconf import open_dict, read_write

    cfg = config.copy()
    with read_write(cfg), open_dict(cfg):
        cfg.pop("hydra", None)
    return cfg


def summarize_sweep(config: DictConfig, head: str = "qpp sweep done") -> None:
    """The sweep summary from the jobs' markers (stderr), recorded in SWEEP.result for the exit status."""
    SWEEP.stop()
    SWEEP.config = None
    sweep_dir = Path(str(config.hydra.sweep.dir))
    outcomes = read_markers(sweep_dir)
    c = count_outcomes(outcomes)
    total = count_jobs(config)
    missing = (total - len(outcomes)) if total is not None and total > len(outcomes) else 0
    c["MISSING"] = missing
    SWEEP.result = c
    failed = c["FAILED"] + c["INVALID"] + c["KILLED"] + missing
    text = (f"{head}: {len(outcomes)} jobs: {c['FINISHED']} run, {c['SKIPPED']} skipped "
            f"(a FINISHED run with the same run key exists; rerun=true forces), {failed} failed")
    if missing:
        text += f" ({missing} never reported)"
    say(text + f"; sweep dir {sweep_dir}")
    bad = [o for o in outcomes if o.get("status") in ("FAILED", "INVALID", "KILLED")]
    for o in bad[:20]:
        say(f"  {o.get('status', '?').lower()}: job {o.get('job')} ({' '.join(o.get('overrides') or [])}): "
            f"{o.get('error', '')}")
    if len(bad) > 20:
        say(f"  ... and {len(bad) - 20} more (see {marker_dir(sweep_dir)})")
