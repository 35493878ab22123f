"""The life of a tracked run: claim its run key, create the MLflow run, end it FINISHED, FAILED or KILLED.

`held_key` holds the run key (one job per key at a time, `qpp.tracking.lease`); `claim_run` finds a FINISHED run of
the key (the job is then skipped) or creates the run; `tracked_run` is the context manager around the run's
body: SIGTERM and SIGHUP raise `Terminated` (an interrupt, like Ctrl-C), a launching process that dies ends the run
KILLED (`watch_parent`), and on the way out the run ends FINISHED (its ``summary.json`` written first),
FAILED (tag ``qpp.error``) or KILLED.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from qpp import tracking
from qpp.console import error_text
from qpp.run.artifacts import write_summary_json, write_summary_quietly
from qpp.run.checks import DivergedError, OutputError, writing
from qpp.tracking import lease
from qpp.tracking import schema as S

log = logging.getLogger("qpp.train")


STOP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))
"""Signals that stop a run like Ctrl-C does (a scheduler's or `kill`'s SIGTERM, a closed terminal's SIGHUP)."""


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP during a run (a scheduler, `kill`, a closed terminal): handled like Ctrl-C, the run ends
    KILLED. `signum` is the signal's number."""

    def __init__(self, message: str = "", signum: int = signal.SIGTERM):
        super().__init__(message)
        self.signum = int(signum)

    @property
    def name(self) -> str:
        """The signal's name (``SIGTERM``)."""
        return signal.Signals(self.signum).name


def _raise_terminated(signum: int, frame: Any) -> None:
    raise Terminated(f"signal {signum}", signum)


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block SIGTERM and SIGHUP raise `Terminated` (main thread only; elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise_terminated) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def interrupt_behind(e: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C or SIGTERM (`Terminated`) behind `e`: `e` itself, or one in its chain of causes.

    A signal whose handler raises while a numba kernel runs comes out of the kernel call as a SystemError
    ("... returned a result with an exception set") whose context is the interrupt: the run is then
    KILLED, as for any interrupt, not FAILED."""
    seen: set[int] = set()
    cur: BaseException | None = e
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return cur
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return None


@contextmanager
def held_key(uri: str, key: str) -> Iterator[None]:
    """Hold run key `key` for the block (`qpp.tracking.lease.hold_key`: a second job of the key waits for the first)."""
    try:
        held = lease.hold_key(tracking.sqlite_path(uri), key, say=log.warning)
        held.__enter__()
    except OSError as e:
        raise tracking.TrackingError(f"tracking.uri={uri}: cannot hold the run key's lock: "
                                     f"{e.filename}: {e.strerror or e}") from None
    try:
        yield
    finally:
        held.__exit__(None, None, None)


def claim_run(client: Any, experiment_id: str, plan: Any, tags: dict[str, str], rerun: bool,
              before_create: Callable[[], None]) -> tuple[Any, Any]:
    """(FINISHED run of the key, None) when the job is to be skipped, else (None, the new RUNNING run).

    RUNNING runs of the key whose owner is gone are marked KILLED first (`qpp.tracking.lease.claim`); `before_create`
    runs just before the run is created. A store that cannot take a new run is a TrackingError."""
    from mlflow.exceptions import MlflowException

    def create() -> Any:
        before_create()
        try:
            return tracking.retry_busy(client.create_run, experiment_id, run_name=plan.run_name, tags=tags)
        except MlflowException as e:  # the store cannot take a new run (full, locked): none was created
            raise tracking.TrackingError(f"tracking store {plan.uri}: cannot create the run: {e.message}") from None

    return lease.claim(client, experiment_id, plan.key, create, rerun=rerun,
                       exclusive=not tracking.is_server(plan.uri), say=log.warning)


@dataclass
class TrackedRun:
    """A RUNNING MLflow run and its job's outcome (summary.json's content)."""

    client: Any
    run_id: str
    artifact_uri: str | None
    out: Path | None
    """The Hydra job folder (None: no job files)."""
    outcome: dict[str, Any]
    summary: dict[str, Any] = field(default_factory=dict)
    """The run's summary metrics, set by the run's body; merged into `outcome` when the run ends FINISHED."""


@contextmanager
def tracked_run(client: Any, run: Any, out: Path | None, outcome: dict[str, Any], uri: str,
                watch_parent: bool = False) -> Iterator[TrackedRun]:
    """The block is the body of `run`; on the way out the run ends.

    Normal exit: FINISHED with `TrackedRun.summary` in the outcome and summary.json written before (a run
    another process ended meanwhile is never set back: the outcome says so). An exception: FAILED with the error
    as tag ``qpp.error``, re-raised (an OutputError again, with the run's id); Ctrl-C, SIGTERM or (with
    `watch_parent`) the launching process dying: KILLED."""
    run_id = run.info.run_id
    outcome["run_id"] = run_id
    watch = lease.ParentWatch() if watch_parent else contextlib.nullcontext()
    beat = lease.Heartbeat(client, run_id) if tracking.is_server(uri) else contextlib.nullcontext()
    tracked = TrackedRun(client, run_id, run.info.artifact_uri, out, outcome)
    try:
        with sigterm_as_interrupt(), watch, beat:
            yield tracked
            if getattr(watch, "gone", False):
                raise KeyboardInterrupt("the launching process died")
            outcome.update(status="FINISHED", **tracked.summary)
            status = tracking.run_status(client, run_id)
            if status != "RUNNING":  # another process ended it (it thought this one gone): never set back
                error = f"marked {status} by another process during the run; not set FINISHED"
                outcome.update(status=status, error=error)
                write_summary_quietly(out, outcome)
                return
            with writing(out, "job summary"):
                write_summary_json(out, outcome)  # before FINISHED: a FINISHED run always has its job files
            client.set_terminated(run_id, "FINISHED")
    except BaseException as e:
        interrupt = interrupt_behind(e)
        if interrupt is not None:
            reason = f"interrupted ({interrupt.name if isinstance(interrupt, Terminated) else 'KeyboardInterrupt'})"
            if getattr(watch, "gone", False):
                reason = "interrupted (the launching process died)"
            end_run(client, run_id, "KILLED", reason)
            write_summary_quietly(out, {**outcome, "status": "KILLED", "error": reason})
            if interrupt is e:
                raise
            raise interrupt from None
        error = f"{type(e).__name__}: {error_text(e)}"
        end_run(client, run_id, "FAILED", error)
        write_summary_quietly(out, {**outcome, "status": "FAILED", "error": error})
        if isinstance(e, (OutputError, DivergedError)):
            raise type(e)(f"{e} (MLflow run {run_id} marked FAILED)", run_id=run_id) from e
        raise
    finally:
        if isinstance(watch, lease.ParentWatch):
            watch.done()  # an orphaned worker exits here, its run ended


def end_run(client: Any, run_id: str, status: str, error: str) -> None:
    """End a run FAILED or KILLED with its error as tag qpp.error, never masking the original exception."""
    try:
        client.set_tag(run_id, S.ERROR, error[:5000])
        client.set_terminated(run_id, status)
    except Exception as e:  # noqa: BLE001 - the store may be what failed
        log.error("could not mark run %s %s: %s", run_id, status, error_text(e))
