"""What a sweep shows while it runs: a tqdm bar on a terminal, else a progress line each tenth of the sweep;
and the launching process's sweep state (`SWEEP`), which the sweep callback and the CLI share.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from qpp.console import say
from qpp.sweep.markers import MarkerReader, count_outcomes

LAUNCHER_LOGGERS = ("hydra._internal.core_plugins.basic_launcher", "hydra_plugins.hydra_joblib_launcher._core",
                    "hydra_plugins.hydra_joblib_launcher.joblib_launcher", "hydra_plugins.qpp_sweeper.launcher",
                    "hydra_plugins.hydra_submitit_launcher.submitit_launcher")
"""Hydra's launchers: "Launching N jobs locally", one "#k : overrides" line per job, joblib's
"Joblib.Parallel(n_jobs=...) is launching N jobs" (INFO lines, hidden unless ``-v``; qpp's sweep line and
per-job result lines say the same)."""


class _Quiet(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno > logging.INFO


_QUIET = _Quiet()

VERBOSE_VAR = "QPP_VERBOSE"
"""Environment variable the training CLI sets to 1 for ``-v`` (worker processes inherit it): a sweep's jobs then
show their per-run result lines on the console."""

JOB_LOGGER = "qpp.train"
"""The logger of each job's result line (``q-env1-s0: converged at episode 232, ...``)."""


class _JobLines(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return not (record.name == JOB_LOGGER and record.levelno == logging.INFO)


_JOB_LINES = _JobLines()


def quiet_launchers(quiet: bool) -> None:
    """Hide (or show again) the INFO lines of `LAUNCHER_LOGGERS`, and tell the sweep's jobs (`VERBOSE_VAR`) to
    keep their result lines off the console (`quiet_job_lines`); warnings and errors always show."""
    import os

    for name in LAUNCHER_LOGGERS:
        logger = logging.getLogger(name)
        logger.removeFilter(_QUIET)
        if quiet:
            logger.addFilter(_QUIET)
    os.environ[VERBOSE_VAR] = "0" if quiet else "1"


def quiet_job_lines() -> None:
    """In a sweep's job: keep its INFO result line off the console unless ``-v`` (`VERBOSE_VAR`): the sweep's
    progress line or bar says how far it is, and the job's log file (Hydra's) still has the line. Called in each
    job: Hydra sets up the job's logging handlers anew for every job."""
    import os

    quiet = os.environ.get(VERBOSE_VAR, "0") != "1"
    for handler in logging.getLogger().handlers:
        if isinstance(handler, logging.StreamHandler) and not isinstance(handler, logging.FileHandler):
            handler.removeFilter(_JOB_LINES)
            if quiet:
                handler.addFilter(_JOB_LINES)


class SweepState:
    """The launching process's sweep state (module level: Hydra pickles callbacks to the workers)."""

    def __init__(self) -> None:
        self.result: dict[str, int] | None = None
        self.config: DictConfig | None = None
        """The running sweep's config (set by on_multirun_start, cleared by its summary): cli's summary if
        Hydra itself stops half-way (a sweep folder that fills up)."""
        self.store: tuple[str, str] | None = None
        """The running sweep's (tracking URI, MLflow experiment), resolved once by on_multirun_start."""
        self.folder: Path | None = None
        """The Hydra run or sweep folder of this process's run or sweep (for cli's error line)."""
        self.prepared: tuple[DictConfig, Any] | None = None
        """A single run's (config, `qpp.run.RunPlan`) that on_run_start checked and prepared, for its job."""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def reset(self) -> None:
        """Forget a previous run or sweep of this process (a CLI called twice, in tests)."""
        self.result = self.config = self.store = self.folder = self.prepared = None

    def take_prepared(self, cfg: DictConfig) -> Any:
        """The RunPlan that on_run_start prepared for `cfg` (once; None for another config, or none)."""
        prepared, self.prepared = self.prepared, None
        return prepared[1] if prepared is not None and prepared[0] == cfg else None

    def start(self, sweep_dir: Path, total: int | None, show: bool) -> None:
        """Follow the sweep's job markers: a tqdm bar on a terminal (`show`), else a `progress_line` each
        tenth of the sweep (serial and parallel launchers alike: the markers are what the jobs leave)."""
        self.result = None
        self._stop.clear()
        bar = None
        if show:
            from tqdm import tqdm

            bar = tqdm(total=total, desc="sweep", unit="job", position=0, dynamic_ncols=True)
        started = time.monotonic()
        every = max(1, (total or 10) // 10)

        markers = MarkerReader(sweep_dir)

        def poll() -> None:
            seen = said = 0
            while True:
                stopping = self._stop.wait(0.5 if bar is not None else 2.0)
                outcomes = markers.read()
                if len(outcomes) != seen:
                    c = count_outcomes(outcomes)
                    if bar is not None:
                        bar.set_postfix(run=c["FINISHED"], skipped=c["SKIPPED"],
                                        failed=c["FAILED"] + c["INVALID"] + c["KILLED"], refresh=False)
                        bar.update(len(outcomes) - seen)
                    elif len(outcomes) - said >= every and not stopping:
                        say(progress_line(c, len(outcomes), total, time.monotonic() - started))
                        said = len(outcomes)
                    seen = len(outcomes)
                if stopping:
                    if bar is not None:
                        bar.close()
                    return

        self._thread = threading.Thread(target=poll, name="qpp-sweep-progress", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None


SWEEP = SweepState()


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    minutes, seconds = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes} min {seconds:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


def progress_line(counts: dict[str, int], done: int, total: int | None, elapsed: float) -> str:
    """``qpp sweep: k/N jobs done (r run, s skipped, f failed), ETA ...``: the sweep's progress without a terminal.
    The ETA assumes the remaining jobs take as long on average as the done ones."""
    failed = counts.get("FAILED", 0) + counts.get("INVALID", 0) + counts.get("KILLED", 0)
    text = (f"qpp sweep: {done}/{total if total is not None else '?'} jobs done ({counts.get('FINISHED', 0)} run, "
            f"{counts.get('SKIPPED', 0)} skipped, {failed} failed), {_duration(elapsed)} so far")
    if total and done and done < total:
        text += f", ETA {_duration(elapsed / done * (total - done))}"
    return text
