"""Processes as owners of runs: who a run's owner is (its tags), and whether it is provably gone.

Every RUNNING run carries its owner in tags (:func:`owner_tags`: host, pid, the process's start time, a heartbeat
that `qpp.tracking.watch.Heartbeat` renews, and in a SLURM job the job and its restart count); :func:`owner_gone`
says when that owner is provably gone (`qpp.tracking.lease` uses it to tell stale runs from live ones).
"""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path

from qpp.tracking import schema, slurm

__all__ = ["HEARTBEAT", "HEARTBEAT_SECONDS", "HOST", "PID", "STALE_AFTER", "STARTED", "child_of", "owner_gone",
           "owner_tags", "parent_gone", "pid_alive", "process_start"]

HOST, PID, STARTED, HEARTBEAT = schema.LEASE_HOST, schema.LEASE_PID, schema.LEASE_STARTED, schema.LEASE_HEARTBEAT
"""Run tags of a run's owner: host name, process id, process start time, last heartbeat (unix seconds)."""

HEARTBEAT_SECONDS = 60.0
"""How often a run on a tracking server renews its heartbeat tag."""

STALE_AFTER = 1800.0
"""Seconds without a heartbeat after which a run of another host is stale (a numba kernel holds the GIL for a
whole run of the simpler presets, so a live run may miss several heartbeats)."""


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
