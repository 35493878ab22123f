"""Run ownership: one job per run key at a time, and a RUNNING run declared stale only when its owner is gone.

A job that starts a run key first *holds the key*, then looks at the key's runs:

* on a SQLite store the key is held with an exclusive ``flock`` on ``<db>-leases/<key>.lock`` beside the
  database (:func:`hold_key`). The kernel drops the lock when its process dies, however it dies (SIGKILL
  included), so a RUNNING run of the key seen by the holder has no live owner: it is marked KILLED. A
  second claimant waits for the lock (saying so once), then finds the first one's FINISHED run and skips;
* on a tracking server (no shared file system) every RUNNING run carries its owner in tags (:func:`owner_tags`:
  host, pid, the process's start time, a heartbeat a thread renews, :class:`Heartbeat`, and in a SLURM job the
  job and its restart count); a run is stale only when :func:`owner_gone`: the same host and the pid dead, or
  the pid reused by a process started at another time, or SLURM says the owner's job incarnation has ended
  (`qpp.tracking.slurm`: cancelled, requeued, its node failed), or a heartbeat older than `STALE_AFTER`. A live
  owner is waited for; two claimants that created their runs at the same moment are settled by the older run
  (start time, then run id), the younger deletes its run.

Who owns a run and when that owner is gone is `qpp.tracking.processes`; the threads of a running job (a server
run's heartbeat, the watch on the launching process: a worker whose launcher died ends its run KILLED and exits)
are `qpp.tracking.watch`. Their names are re-exported here.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from qpp.tracking import schema
from qpp.tracking.identity import find_runs
from qpp.tracking.locks import real_path
from qpp.tracking.processes import (HEARTBEAT, HEARTBEAT_SECONDS, HOST, PID, STALE_AFTER, STARTED,  # noqa: F401
                                    child_of, owner_gone, owner_tags, parent_gone, pid_alive, process_start)
from qpp.tracking.watch import EXIT_ORPHANED, Heartbeat, ParentWatch, job_running, watch_launcher  # noqa: F401

__all__ = ["HEARTBEAT_SECONDS", "STALE_AFTER", "Heartbeat", "ParentWatch", "claim", "hold_key", "owner_gone",
           "owner_tags", "pid_alive", "process_start", "reap", "watch_launcher"]

POLL_SECONDS = 0.2
"""How often a waiting claimant tries the key again."""

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------------------
# Holding a run key


def lock_path(db: Path, key: str) -> Path:
    """The lock file of run key `key` of the SQLite store `db` (beside its resolved file: every name of the store
    shares it)."""
    return Path(f"{real_path(db)}-leases") / f"{key}.lock"


@contextlib.contextmanager
def hold_key(db: Path | None, key: str, say: Callable[[str], None] | None = None) -> Iterator[None]:
    """Hold run key `key` of SQLite store `db` for the block, waiting while another process holds it (`say`
    is told once whom it waits for). No-op for a server (`db` None) or where fcntl is missing."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        db = None
    if db is None:
        yield
        return
    path = lock_path(db, key)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        told = False
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if not told and say is not None:
                    holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
                    say(f"run key {key[:12]} is being run by {holder}: waiting for it")
                    told = True
                time.sleep(POLL_SECONDS)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        try:
            yield
        finally:
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def reap(client: Any, runs: list, reason: str, exclusive: bool) -> tuple[list[str], list]:
    """Mark the RUNNING `runs` whose owner is gone KILLED (tag qpp.error = `reason`); return (their ids, the
    runs whose owner is alive). `exclusive`: the caller holds the key (`hold_key`), so no RUNNING run of it
    has a live owner."""
    killed, alive = [], []
    for r in runs:
        if r.info.status != "RUNNING":
            continue
        if exclusive or owner_gone(r.data.tags):
            client.set_tag(r.info.run_id, schema.ERROR, reason)
            client.set_terminated(r.info.run_id, "KILLED")
            killed.append(r.info.run_id)
        else:
            alive.append(r)
    return killed, alive


def first_claim(runs: list) -> Any:
    """Of RUNNING runs of one key with live owners, the one that keeps the key: the oldest (start time, id)."""
    return min(runs, key=lambda r: (r.info.start_time, r.info.run_id))


STALE_REASON = "left RUNNING by a process that is gone; superseded by a new start"


def claim(client: Any, experiment_id: str, key: str, create: Callable[[], Any], rerun: bool, exclusive: bool,
          say: Callable[[str], None] | None = None, wait: float = 2.0) -> tuple[Any, Any]:
    """Claim run key `key`: (a FINISHED run to skip to, None) or (None, the new run `create()` made).

    RUNNING runs of the key whose owner is gone end KILLED first; a live owner (a server: `exclusive` False)
    is waited for, polling every `wait` seconds; a FINISHED run then means skip unless `rerun`. On a server
    two claimants may create their runs at once: the younger deletes its run and waits for the older."""
    told = False
    while True:
        runs = find_runs(client, experiment_id, key, ("RUNNING", "FINISHED"))  # one query for both
        killed, alive = reap(client, [r for r in runs if r.info.status == "RUNNING"], STALE_REASON, exclusive)
        if killed:
            log.info("marked %d stale RUNNING run(s) KILLED: %s", len(killed), ", ".join(killed))
        if alive:
            if not told and say is not None:
                owner = alive[0].data.tags
                say(f"run key {key[:12]} is being run by pid {owner.get(PID)} on {owner.get(HOST)} "
                    f"(MLflow run {alive[0].info.run_id}): waiting for it")
                told = True
            time.sleep(wait)
            continue
        if not rerun:
            finished = [r for r in runs if r.info.status == "FINISHED"]
            if finished:
                return finished[0], None
        run = create()
        if exclusive:
            return None, run
        rivals = [r for r in find_runs(client, experiment_id, key, ("RUNNING",))
                  if r.info.run_id != run.info.run_id and not owner_gone(r.data.tags)]
        if not rivals or first_claim([*rivals, run]) is run:
            return None, run
        client.set_terminated(run.info.run_id, "KILLED")
        client.delete_run(run.info.run_id)
