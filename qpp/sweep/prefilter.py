"""A resumed sweep's finished jobs, skipped before launch.

Run the same sweep again (after a kill, or `make study` after `make study`) and every job whose run key has a
FINISHED run is skipped. The job used to find that out itself: composed its config, made its folder and Hydra's
files, held its run key and asked the store, ~0.19 s a job on 2 workers (24 minutes of `make study-full`,
re-checking the 7,312 runs `make study` had finished). Now qpp's sweeper finds them while it checks the sweep's
jobs (`noter`: on each job's composed config, the config the checks read): one query an experiment for the run
keys of its FINISHED runs (`qpp.tracking.finished_keys`), then each job's run key, only in experiments that have
such runs. The launcher (qpp's joblib launcher, Hydra's basic one through `SkippingLauncher`) then ends those jobs
SKIPPED without launching them (`job_returns`), with the outcome, marker and summary.json their workers would
have written. Everything else is launched as before: ``rerun=true``, a key that also has a RUNNING run (its owner
may be gone: the job reaps it, or waits for it), a job whose config or store cannot be read here.
``QPP_SKIP_BEFORE_LAUNCH=0`` turns it off (`benchmarks/resume.py` compares the two).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf, open_dict

log = logging.getLogger("qpp.train")

__all__ = ["OFF_VAR", "forget", "job_returns", "noter"]

OFF_VAR = "QPP_SKIP_BEFORE_LAUNCH"
"""Set to 0, every job is launched and finds its FINISHED run itself."""

_FOUND: dict[int, dict[str, Any]] = {}
"""This sweep's jobs to skip: job number -> its outcome, with ``lines``, the job's overrides as the sweeper had them."""

_STORES: dict[tuple[str, str], tuple[tuple[str, str], Any]] = {}
"""This sweep's ((tracking URI resolved, experiment), `qpp.tracking.finished_keys` of them) of each
(``tracking.uri`` as configured, experiment): the URI resolved and the store asked once a sweep, not once a job."""


def forget() -> None:
    """Start of a sweep: nothing found yet (a process runs several sweeps: `pipelines.reproduce`)."""
    _FOUND.clear()
    _STORES.clear()


def noter(first: int, basic: bool) -> Callable[[int, list, DictConfig], None]:
    """``note(number in the batch, parsed overrides, composed config)`` for the sweeper's check of a batch whose
    first job is number `first`: records the job if its run key has a FINISHED run and no RUNNING one. `basic`:
    Hydra's basic launcher's job ids (the number), else joblib's (``<name>_<number>``)."""
    from hydra_plugins.qpp_sweeper import set_task_overrides

    from qpp import tracking

    def note(num: int, parsed: list, cfg: DictConfig) -> None:
        if os.environ.get(OFF_VAR, "1") == "0":
            return
        idx = first + num
        try:
            if bool(cfg.get("rerun", False)):
                return
            named = (str(OmegaConf.select(cfg, "tracking.uri")), tracking.experiment_name(cfg))
            if named not in _STORES:
                target = tracking.target(cfg)
                where = (target.uri, target.experiment)
                _STORES[named] = (where, tracking.finished_keys(*where))
            where, found = _STORES[named]
            if not found or not found[1]:
                return
            key = tracking.run_key(OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"]))
            if key not in found[1]:
                return
            with open_dict(cfg.hydra):  # the job's own fields, as its launcher sets them, for its folder's name
                cfg.hydra.job.num = idx
                cfg.hydra.job.id = idx if basic else f"{cfg.hydra.job.name}_{idx}"
            task = set_task_overrides(cfg, parsed)
            out = Path(str(OmegaConf.select(cfg, "hydra.sweep.dir"))) / str(OmegaConf.select(cfg,
                                                                                  "hydra.sweep.subdir"))
        except Exception as e:  # noqa: BLE001 - the job itself will say what is wrong
            log.debug("job %s: not checked before launch: %s", idx, e)
            return
        run_id, run_name, metrics = found[1][key]
        _FOUND[idx] = {
            "status": "SKIPPED", "run_id": run_id, "run_name": run_name, "run_key": key,
            "experiment": where[1], "experiment_id": found[0], "tracking_uri": where[0],
            "output_dir": str(out.expanduser().absolute()), **{k: v for k, v in metrics.items() if "/" not in k},
            "lines": tuple(o.input_line for o in parsed), "overrides": [o.input_line for o in task]}

    return note


def job_returns(config: DictConfig, jobs: Sequence[tuple[int, Sequence[str]]], sweep_dir: Path) -> dict[int, Any]:
    """{job number: the JobReturn (Hydra's) its job would have given} for the jobs ((number, overrides)) the
    sweeper found FINISHED, each one's summary.json and marker written as its job would have; says how many."""
    from hydra.core.utils import JobReturn, JobStatus

    from qpp.console import say
    from qpp.run.artifacts import write_summary_json
    from qpp.sweep.markers import write_marker
    from qpp.sweep.progress import quiet_job_lines
    from qpp.sweep.task import log_outcome

    done: dict[int, Any] = {}
    quiet_job_lines()  # the jobs' result lines on the console with -v only, as from their jobs
    for idx, overrides in jobs:
        found = _FOUND.get(idx)
        if found is None or found["lines"] != tuple(overrides):
            continue
        outcome = {k: v for k, v in found.items() if k not in ("lines", "overrides")}
        try:
            write_summary_json(Path(outcome["output_dir"]), outcome)
        except OSError as e:  # its job is refused for it, and says so
            log.debug("job %s: %s", idx, e)
            continue
        outcome.update(job=idx, overrides=list(found["overrides"]))
        write_marker(sweep_dir, idx, outcome)
        log_outcome(outcome)  # its line, shown with -v as its job's would be
        ret = JobReturn()
        ret.overrides = list(found["overrides"])
        ret.working_dir = outcome["output_dir"]
        ret.task_name = str(config.hydra.job.name)
        ret.status = JobStatus.COMPLETED
        ret.return_value = outcome
        done[idx] = ret
    if done:
        say(f"qpp sweep: {len(done)} of {len(jobs)} jobs have a FINISHED run of their run key: skipped before "
            "launch (rerun=true runs them again)")
    return done
