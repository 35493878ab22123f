"""A Hydra job of the training entry point: one `qpp.run.run_job` with what Hydra knows of the job, and the
exit status of the whole command (`exit_status`, `interrupted`, `folder_error`) for `pipelines.train.cli`.

In a multirun a failing job never stops the sweep: its outcome is left as a marker (`qpp.sweep.markers`).
"""

from __future__ import annotations

import logging
import os
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from qpp import variant
from qpp.console import error_text, say
from qpp.errors import EXIT_USER_ERROR, QppError
from qpp.run import FOLDER_ERRNOS, Terminated, progress_enabled, run_job
from qpp.sweep.callback import reap_sweep, summarize_sweep
from qpp.sweep.markers import write_marker
from qpp.sweep.progress import SWEEP, quiet_job_lines
from qpp.tracking import lease
from qpp.tracking import schema as S

log = logging.getLogger("qpp.train")

CHECKING_SWEEPER = "QppSweeper"
"""The sweeper that runs every check of every job before the first starts (hydra_plugins.qpp_sweeper): its jobs
skip `qpp.run.check_values`."""


def in_multirun() -> bool:
    """Whether this Hydra job is one of a multirun."""
    return HydraConfig.get().mode == RunMode.MULTIRUN


def single_job(cfg: DictConfig) -> dict[str, Any]:
    """The job of a single run: `run_job` on the RunPlan that the callback prepared (`SWEEP.prepared`, when it
    is this config's), in Hydra's run folder. A user's mistake is raised (a QppError)."""
    hc = HydraConfig.get()
    outcome = run_job(cfg, output_dir=hc.runtime.output_dir, overrides=list(hc.overrides.task),
                      declared=variant.declared_values(hc.sweeper.get("params")), plan=SWEEP.take_prepared(cfg))
    log_outcome(outcome)
    return outcome


def sweep_job(cfg: DictConfig) -> dict[str, Any]:
    """A job of a multirun: `run_job`, its outcome left as the job's marker whatever happens (a user's mistake:
    INVALID, or FAILED when its run had started; an exception: FAILED). Ctrl-C is re-raised."""
    hc = HydraConfig.get()
    overrides = list(hc.overrides.task)
    in_process = "BasicLauncher" in str(hc.launcher.get("_target_", ""))
    launcher = os.getppid()  # a worker's launching process (in_process: not watched)
    checked = str(hc.sweeper.get("_target_", "")).endswith(CHECKING_SWEEPER)
    num, sweep_dir = hc.job.num, hc.sweep.dir
    show = progress_enabled() and in_process  # parallel workers: the sweep line only
    quiet_job_lines()
    if not in_process:
        lease.watch_launcher(launcher)  # between jobs: an orphaned worker exits at once
    try:
        with lease.job_running():
            outcome = run_job(cfg, output_dir=hc.runtime.output_dir, overrides=overrides, show_progress=show,
                              progress_position=1, watch_parent=not in_process,
                              declared=variant.declared_values(hc.sweeper.get("params")), checked=checked)
    except QppError as e:
        # refused before any run (INVALID), or a folder found full during the run (its run ended FAILED)
        outcome = {"status": "FAILED" if getattr(e, "run_id", None) else "INVALID", "error": error_text(e)}
        say(f"error: job {num} ({' '.join(overrides)}): {error_text(e)}")
    except KeyboardInterrupt:
        write_marker(sweep_dir, num, {"status": "KILLED", "job": num, "overrides": overrides, "error": "interrupted"})
        raise
    except Exception as e:  # noqa: BLE001 - marked FAILED in MLflow by run_job; the sweep goes on
        outcome = {"status": "FAILED", "error": f"{type(e).__name__}: {error_text(e)}"}
        log.error("job %s (%s) failed", num, " ".join(overrides), exc_info=True)
    outcome.update(job=num, overrides=overrides)
    write_marker(sweep_dir, num, outcome)
    log_outcome(outcome)
    if not in_process and lease.parent_gone(launcher):
        # the launching process died after this job's run ended (its watch ends only a run it sees running): no
        # one will send this worker another job, so it exits now rather than idle until the pool's timeout
        log.error("the launching process %d is gone: this worker exits", launcher)
        os._exit(lease.EXIT_ORPHANED)
    return outcome


def log_outcome(outcome: dict[str, Any]) -> None:
    """The job's result line in its log (converged or censored, path, time, run id; or skipped)."""
    status = outcome.get("status")
    name = outcome.get("run_name")
    if status == "SKIPPED":
        log.info("%s: skipped, FINISHED run %s has the same run key (rerun=true forces)", name, outcome["run_id"])
    elif status == "FINISHED":
        e = outcome.get(S.EPISODES_TO_CONVERGENCE)
        conv = f"converged at episode {e}" if e is not None else f"censored at {outcome.get(S.N_EPISODES)} episodes"
        log.info("%s: %s, path %s (optimal %s), trained in %.3g s; MLflow run %s", name, conv,
                 outcome.get(S.PATH_LENGTH), outcome.get(S.OPTIMAL_LENGTH), outcome.get(S.TRAIN_SECONDS) or 0.0,
                 outcome.get("run_id"))


def interrupted(e: KeyboardInterrupt) -> int:
    """Ctrl-C, SIGTERM or SIGHUP of the command: the interrupted sweep's runs end KILLED; one line; 128 + the
    signal's number (130, 143, 129)."""
    SWEEP.stop()
    if SWEEP.config is not None:
        reap_sweep(SWEEP.config)
    say(f"error: interrupted ({e.name if isinstance(e, Terminated) else 'Ctrl-C'})")
    return 128 + e.signum if isinstance(e, Terminated) else 130


def folder_error(e: OSError) -> int | None:
    """Hydra's own files (a job folder's .hydra/) when a folder fills up or turns read-only half-way: one line and
    the sweep's summary so far, exit status 2; None for another OSError (a bug: its traceback)."""
    if e.errno not in FOLDER_ERRNOS:
        return None
    where = e.filename or (f"the Hydra folder {SWEEP.folder}" if SWEEP.folder else "Hydra's job files")
    say(f"error: cannot write {where}: {e.strerror or e}")
    if SWEEP.config is not None:
        summarize_sweep(SWEEP.config, head="qpp sweep stopped")
    return EXIT_USER_ERROR


def exit_status() -> int:
    """0 (a single run, or every job FINISHED or SKIPPED), 2 when a job was INVALID, 1 when one failed, was
    killed or never reported."""
    result = SWEEP.result
    if result:
        if result.get("INVALID"):
            return EXIT_USER_ERROR
        if result.get("FAILED") or result.get("KILLED") or result.get("MISSING"):
            return 1
    return 0
