"""Threads of a running job: a server run's heartbeat, and a worker process that ends when its launcher dies.

A job that runs in a process of its own (joblib's loky workers, submitit) watches its launching process: during
a run :class:`ParentWatch` ends the run KILLED and the worker exits; between runs :func:`watch_launcher` ends the
idle worker at once (a loky worker would otherwise wait for jobs that never come, holding the store and its
memory).
"""

from __future__ import annotations

import _thread
import contextlib
import logging
import os
import threading
import time
from collections.abc import Iterator
from typing import Any

from qpp.tracking.processes import HEARTBEAT, HEARTBEAT_SECONDS, parent_gone

__all__ = ["EXIT_ORPHANED", "Heartbeat", "ParentWatch", "job_running", "watch_launcher"]

EXIT_ORPHANED = 70
"""The exit status of a worker whose launching process is gone."""

log = logging.getLogger("qpp.tracking.lease")


class Heartbeat:
    """Renews tag `HEARTBEAT` of a run every `HEARTBEAT_SECONDS` from a daemon thread (server runs)."""

    def __init__(self, client: Any, run_id: str, every: float = HEARTBEAT_SECONDS):
        self._client, self._run_id, self._every = client, run_id, every
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, name="qpp-heartbeat", daemon=True)

    def _beat(self) -> None:
        while not self._stop.wait(self._every):
            try:
                self._client.set_tag(self._run_id, HEARTBEAT, f"{time.time():.0f}")
            except Exception as e:  # noqa: BLE001 - a missed beat is retried; the run itself reports store errors
                log.warning("heartbeat of run %s: %s", self._run_id, e)

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()


class ParentWatch:
    """Within the block, a daemon thread polls whether the process that launched this one (its parent at
    entry) is gone; then it interrupts the main thread (KeyboardInterrupt: the run ends KILLED), and once the
    caller says `done` (its run ended), or `grace` seconds later, ends this process (`EXIT_ORPHANED`).

    A numba kernel holds the GIL: the interrupt lands when the kernel returns (between episodes, or at the
    end of a run that is one kernel call); `gone` lets the caller check before it marks a run FINISHED."""

    def __init__(self, every: float = 0.5, grace: float = 60.0):
        self.parent = os.getppid()
        self.gone = False
        self._every, self._grace = every, grace
        self._left = threading.Event()
        self._ended = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="qpp-parent-watch", daemon=True)

    def _watch(self) -> None:
        while not self._left.wait(self._every):
            if parent_gone(self.parent):
                self.gone = True
                log.error("the launching process %d is gone: ending this job", self.parent)
                _thread.interrupt_main()
                self._ended.wait(self._grace)
                os._exit(EXIT_ORPHANED)

    def __enter__(self) -> ParentWatch:
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        if not self.gone:
            self._left.set()

    def done(self) -> None:
        """The caller has ended its run: a watcher that found the parent gone now ends this process."""
        self._left.set()
        self._ended.set()
        if self.gone:
            self._thread.join(timeout=5)


_JOBS = [0]
"""Jobs running in this process now (`job_running`): the launcher watch leaves them to their `ParentWatch`."""
_JOBS_LOCK = threading.Lock()
_WATCHING: list[int] = []
"""The launching process this process watches (`watch_launcher`), once started."""


@contextlib.contextmanager
def job_running() -> Iterator[None]:
    """Within the block a job runs: `watch_launcher` does not end the process (its run's `ParentWatch` does)."""
    with _JOBS_LOCK:
        _JOBS[0] += 1
    try:
        yield
    finally:
        with _JOBS_LOCK:
            _JOBS[0] -= 1


def watch_launcher(parent: int, every: float = 0.5) -> None:
    """From now on end this process (`EXIT_ORPHANED`) within `every` seconds of `parent`, its launching process,
    being gone while no job runs in it (`job_running`). Once per process (later calls do nothing)."""
    if _WATCHING:
        return
    _WATCHING.append(parent)

    def watch() -> None:
        while True:
            time.sleep(every)
            with _JOBS_LOCK:
                if _JOBS[0] == 0 and parent_gone(parent):
                    log.error("the launching process %d is gone: this idle worker exits", parent)
                    os._exit(EXIT_ORPHANED)

    threading.Thread(target=watch, name="qpp-launcher-watch", daemon=True).start()
