"""A joblib sweep stopped by any signal leaves no process behind: SIGTERM, SIGINT or SIGHUP to its process group,
or SIGKILL of its launcher alone, and every loky worker and loky's resource tracker exit within seconds, the runs
ended KILLED. Jobs are held mid-run on a marker file (tests/slurm_hook's QPP_TEST_BLOCK), never on timing; the
fast tests prove the pieces (SIGHUP as an interrupt, an idle worker's watch on its launcher)."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from qpp.run import Terminated, sigterm_as_interrupt
from qpp.tracking import lease

HOOK = Path(__file__).parent / "slurm_hook"
SAFETY = 600.0
"""Seconds a wait on a state may last at most (a safety net on a loaded machine)."""


def _wait(predicate, what: str, timeout: float = SAFETY) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"never {what}"
        time.sleep(0.1)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_raise_an_interrupt_that_names_the_signal(sig):
    """Within a run SIGTERM and SIGHUP raise Terminated (the run then ends KILLED, naming it); afterwards the
    previous handler is back."""
    before = signal.getsignal(sig)
    with pytest.raises(Terminated) as info, sigterm_as_interrupt():
        os.kill(os.getpid(), sig)
        time.sleep(5)
    assert info.value.signum == sig and info.value.name == signal.Signals(sig).name
    assert signal.getsignal(sig) is before


ORPHAN = """
import os, sys, time
from pathlib import Path
from qpp.tracking import lease
launcher = os.getppid()
lease.watch_launcher(launcher, every=0.1)
busy = Path(sys.argv[1])
if busy.name.startswith("busy"):
    with lease.job_running():
        Path(sys.argv[2]).write_text(str(os.getpid()))
        while not busy.exists():
            time.sleep(0.05)
        Path(sys.argv[3]).write_text("job done")
else:
    Path(sys.argv[2]).write_text(str(os.getpid()))
time.sleep(600)
"""
"""A worker: it watches its launcher, then idles (or runs a job until the file argv[1] exists)."""


def _orphan(tmp_path: Path, busy: bool) -> tuple[int, subprocess.Popen]:
    """A launcher that starts the `ORPHAN` worker and waits; returns (the worker's pid, the launcher)."""
    args = [str(tmp_path / ("busy-release" if busy else "idle")), str(tmp_path / "pid"), str(tmp_path / "done")]
    launcher = subprocess.Popen([sys.executable, "-c", "import subprocess, sys, time\n"
                                 f"subprocess.Popen([sys.executable, '-c', {ORPHAN!r}, *{args!r}])\ntime.sleep(600)"])
    _wait(lambda: (tmp_path / "pid").exists() and (tmp_path / "pid").read_text(), "saw the worker start")
    return int((tmp_path / "pid").read_text()), launcher


def test_an_idle_worker_exits_once_its_launcher_is_gone(tmp_path):
    worker, launcher = _orphan(tmp_path, busy=False)
    assert lease.pid_alive(worker)
    launcher.kill()
    launcher.wait()
    _wait(lambda: not lease.pid_alive(worker), "saw the orphaned worker exit", 60)


def test_a_worker_in_a_job_is_left_to_its_run_and_exits_after_it(tmp_path):
    """While a job runs (its run's ParentWatch ends it), the launcher watch does not end the worker; once the job
    is over, it does."""
    worker, launcher = _orphan(tmp_path, busy=True)
    launcher.kill()
    launcher.wait()
    time.sleep(1.0)  # ten polls of the watch: it must leave the job alone
    assert lease.pid_alive(worker) and not (tmp_path / "done").exists()
    (tmp_path / "busy-release").write_text("go")
    _wait(lambda: (tmp_path / "done").exists(), "saw the job end")
    _wait(lambda: not lease.pid_alive(worker), "saw the worker exit after its job", 60)


def _group(pgid: int) -> set[int]:
    """Every live process of process group `pgid`."""
    found = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2:].split()
            if int(fields[2]) == pgid and fields[0] not in ("Z", "X"):
                found.add(int(entry.name))
    return found


@pytest.mark.slow
@pytest.mark.parametrize("how", ["SIGTERM", "SIGINT", "SIGHUP", "SIGKILL-launcher"])
def test_a_stopped_joblib_sweep_leaves_no_worker_and_no_resource_tracker(tmp_path, how):
    """Two loky workers held mid-run (RUNNING runs): the signal (to the group, or SIGKILL to the launcher alone)
    leaves no process of the group alive within a minute, and both runs KILLED."""
    db = tmp_path / "s.db"
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", "QPP_TEST_BLOCK": f"{tmp_path}:0,1",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(HOOK), os.environ.get("PYTHONPATH")]))}
    for var in ("HYDRA_FULL_ERROR", "QPP_PROGRESS", "QPP_ARGV"):
        env.pop(var, None)
    proc = subprocess.Popen([sys.executable, "-m", "pipelines.train", "-m", "seed=0,1", "train.max_episodes=30",
                             f"tracking.uri=sqlite:///{db}", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
                             f"hydra.sweep.dir={tmp_path / 'sw'}"], cwd=tmp_path, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _wait(lambda: all((tmp_path / f"waiting-s{s}-r0").exists() for s in (0, 1)) or proc.poll() is not None,
              "saw both jobs held")
        assert proc.poll() is None, proc.stderr.read()[-3000:]
        members = _group(proc.pid) - {proc.pid}
        assert len(members) >= 3, members  # two workers and the resource tracker at least
        if how == "SIGKILL-launcher":
            os.kill(proc.pid, signal.SIGKILL)
        else:
            os.killpg(proc.pid, getattr(signal, how))
        proc.communicate(timeout=SAFETY)
        _wait(lambda: not (members & _group(proc.pid)), "saw every worker and the resource tracker exit", 60)
    finally:
        for pid in _group(proc.pid):
            os.kill(pid, signal.SIGKILL)
    con = sqlite3.connect(db)
    statuses = sorted(r[0] for r in con.execute("SELECT status FROM runs"))
    con.close()
    assert statuses == ["KILLED", "KILLED"]
