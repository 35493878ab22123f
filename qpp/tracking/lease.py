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

A job that runs in a process of its own (joblib's loky workers, submitit) also watches its launching process
(:class:`ParentWatch`): when that dies, the run ends KILLED and the worker exits, instead of training on and
setting its run FINISHED behind a restarted sweep's back.
"""

from __future__ import annotations

import _thread
import contextlib
import logging
import os
import socket
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from qpp.tracking import schema, slurm
from qpp.tracking.identity import find_runs
from qpp.tracking.locks import real_path

__all__ = ["HEARTBEAT_SECONDS", "STALE_AFTER", "Heartbeat", "ParentWatch", "claim", "hold_key", "owner_gone",
           "owner_tags", "pid_alive", "process_start", "reap"]

HOST, PID, STARTED, HEARTBEAT = schema.LEASE_HOST, schema.LEASE_PID, schema.LEASE_STARTED, schema.LEASE_HEARTBEAT
"""Run tags of a run's owner: host name, process id, process start time, last heartbeat (unix seconds)."""

HEARTBEAT_SECONDS = 60.0
"""How often a run on a tracking server renews its heartbeat tag."""

STALE_AFTER = 1800.0
"""Seconds without a heartbeat after which a run of another host is stale (a numba kernel holds the GIL for a
whole run of the simpler presets, so a live run may miss several heartbeats)."""

POLL_SECONDS = 0.2
"""How often a waiting claimant tries the key again."""

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------------------
# Processes


def process_start(pid: int) -> str | None:
    """When process `pid` started, as ``<boot id>:<clock ticks since boot>`` (Linux /proc); None if unknown.

    Two processes with the same pid on one host have different start times, so (pid, start) names one."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        boot = Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2:].split()
    return f"{boot}:{fields[19]}" if len(fields) > 19 else None


def pid_alive(pid: int) -> bool:
    """True while process `pid` exists and is not a zombie (a killed child not yet reaped is gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True  # no /proc: kill(0) is all we know
    return stat[stat.rindex(")") + 2:][:1] not in ("Z", "X")


def parent_gone(parent: int) -> bool:
    """Whether this process's parent at some earlier moment, `parent`, has died since (this process was
    re-parented, or `parent` is no longer alive)."""
    return os.getppid() != parent or not pid_alive(parent)


def child_of(tags: dict[str, str], parent: int) -> bool:
    """True when the owner in `tags` is a live process of this host whose parent is `parent`."""
    if tags.get(HOST) != socket.gethostname() or not tags.get(PID, "").isdigit():
        return False
    try:
        stat = Path(f"/proc/{tags[PID]}/stat").read_text()
    except OSError:
        return False
    fields = stat[stat.rindex(")") + 2:].split()
    return len(fields) > 1 and fields[1] == str(parent) and pid_alive(int(tags[PID]))


def owner_tags() -> dict[str, str]:
    """This process as the owner of a run: tags for `create_run`."""
    pid = os.getpid()
    return {HOST: socket.gethostname(), PID: str(pid), STARTED: process_start(pid) or "",
            HEARTBEAT: f"{time.time():.0f}", **slurm.job_tags()}


def owner_gone(tags: dict[str, str], now: float | None = None, host: str | None = None) -> bool:
    """True when the owner of a run with `tags` is provably gone (see the module doc).

    A run without owner tags (logged by an older qpp) is gone: that is how such runs were always treated."""
    if PID not in tags:
        return True
    now = time.time() if now is None else now
    if tags.get(HOST) == (socket.gethostname() if host is None else host):
        try:
            pid = int(tags[PID])
        except ValueError:
            return True
        if not pid_alive(pid):
            return True
        started = tags.get(STARTED)
        current = process_start(pid)
        return bool(started and current and started != current)
    if slurm.job_gone(tags):  # another host: SLURM knows at once when the owner's job incarnation has ended
        return True
    try:
        beat = float(tags.get(HEARTBEAT, "0"))
    except ValueError:
        return True
    return now - beat > STALE_AFTER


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


# --------------------------------------------------------------------------------------------------
# Threads of a running job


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
    caller says `done` (its run ended), or `grace` seconds later, ends this process (exit status 70).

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
                os._exit(70)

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
