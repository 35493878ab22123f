"""Starting, checking and stopping the cluster's daemons (munged, mariadbd, slurmdbd, slurmctld, slurmd).

Each daemon runs in the foreground of a process of its own session (`spawn`), its output in ``log/<name>.out``,
so its pid is known at once and its errors are in one place. A pid is only ever signalled when that process
is provably one of this folder's (`ours`: its command line or environment names the folder).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

from qpp.errors import QppError

START_TIMEOUT = 120.0
"""Seconds a daemon may take to answer (a safety net only: each start waits on the daemon's own answer)."""

STOP_TIMEOUT = 30.0
"""Seconds between SIGTERM and SIGKILL when a daemon is stopped."""


class ClusterError(QppError, RuntimeError):
    """The cluster cannot be started or stopped: one line for the user."""


def alive(pid: int) -> bool:
    """True while `pid` exists and is no zombie."""
    try:
        os.kill(pid, 0)
        stat = Path(f"/proc/{pid}/stat").read_text()
    except (OSError, ValueError):
        return False
    return stat[stat.rindex(")") + 2:][:1] not in ("Z", "X")


def ours(pid: int | None, root: Path) -> bool:
    """Whether `pid` is a live process of the cluster folder `root` (its command line or environment names it)."""
    if not pid or not alive(pid):
        return False
    needle = (str(root).rstrip("/") + "/").encode()
    for part in ("cmdline", "environ"):
        with contextlib.suppress(OSError):
            if needle in Path(f"/proc/{pid}/{part}").read_bytes():
                return True
    return False


def pid_file(path: Path) -> int | None:
    """The pid in a daemon's pid file, or None."""
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def spawn(name: str, argv: list[str], log: Path, env: dict[str, str], cwd: Path) -> int:
    """Start `argv` (a daemon in the foreground) in a session of its own, output to `log`; its pid."""
    with open(log, "ab") as out:
        try:
            proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                    env=env, cwd=cwd, start_new_session=True)
        except OSError as e:
            raise ClusterError(f"cannot start {name} ({argv[0]}): {e.strerror or e}") from None
    return proc.pid


def tail(path: Path, lines: int = 3) -> str:
    """The last non-empty lines of a log, joined into one line ('' when there is none)."""
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return ""
    return " | ".join([line.strip() for line in text.splitlines() if line.strip()][-lines:])


def wait_ready(name: str, ready: Callable[[], bool], pid: int, log: Path, timeout: float = START_TIMEOUT) -> None:
    """Poll `ready` until it holds; a daemon that exits first, or no answer in `timeout`, is a ClusterError
    quoting the end of its log."""
    deadline = time.monotonic() + timeout
    while True:
        if ready():
            return
        if not alive(pid):
            raise ClusterError(f"{name} exited at start: {tail(log) or 'no output'} (log {log})")
        if time.monotonic() > deadline:
            raise ClusterError(f"{name} did not answer within {timeout:g} s: {tail(log) or 'no output'} (log {log})")
        time.sleep(0.2)


def stop(pid: int, timeout: float = STOP_TIMEOUT) -> None:
    """SIGTERM `pid`, wait until it is gone, SIGKILL after `timeout`."""
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + timeout
    while alive(pid):
        if time.monotonic() > deadline:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
            deadline = time.monotonic() + 5
        time.sleep(0.1)


def quiet(argv: list[str], env: dict[str, str] | None = None, timeout: float = 30.0) -> subprocess.CompletedProcess:
    """Run a client command (sinfo, scontrol, munge, mariadb), output captured; a missing program or a
    timeout is a failed result, never an exception."""
    try:
        return subprocess.run(argv, capture_output=True, text=True, env=env, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as e:
        return subprocess.CompletedProcess(argv, 127, "", str(e))


def port_open(port: int) -> bool:
    """Whether something listens on 127.0.0.1:`port`."""
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex(("127.0.0.1", port)) == 0


def port_free(port: int) -> bool:
    """Whether 127.0.0.1:`port` can be bound (as a server binds it: a port in TIME_WAIT is free)."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True
