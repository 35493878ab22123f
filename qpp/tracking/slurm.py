"""What SLURM says of a run's owner: the job incarnation a run was started in, and whether it has ended.

A run started inside a SLURM job carries the job in its owner tags (`job_tags`): ``SLURM_JOB_ID`` (an array
task's own id), ``SLURM_RESTART_COUNT`` (0 for the first start; SLURM counts up each time it requeues the job:
``scontrol requeue``, a preemption with PreemptMode=REQUEUE, a node failure) and ``SLURM_CLUSTER_NAME``. One
incarnation of a job owns a run; a requeued job is a new incarnation that starts its run again from the first
episode (qpp has no checkpoints), so its previous run, when still RUNNING, has no owner left.

`job_gone` asks the controller (``scontrol show job``): the owner is gone when the job has left the states in
which its processes run, or runs again with another restart count, or SLURM no longer knows the job id (it
forgets ended jobs after MinJobAge). It cannot tell (None) when the claimant has no ``scontrol``, belongs to
another cluster, or the controller does not answer; `qpp.tracking.lease` then falls back to the heartbeat.
"""

from __future__ import annotations

import functools
import os
import shutil
import subprocess

from qpp.tracking import schema

JOB, RESTARTS, CLUSTER = schema.LEASE_SLURM_JOB, schema.LEASE_SLURM_RESTARTS, schema.LEASE_SLURM_CLUSTER
"""Owner tags of a run started in a SLURM job."""

RUNNING_STATES = frozenset({"RUNNING", "COMPLETING", "CONFIGURING", "SUSPENDED", "STOPPED", "SIGNALING",
                            "STAGE_OUT", "RESIZING"})
"""Job states in which the incarnation's processes may still run (SUSPENDED and STOPPED ones resume)."""

TIMEOUT = 10.0
"""Seconds ``scontrol`` may take before SLURM counts as not answering."""


def job_tags(env: dict[str, str] | os._Environ = os.environ) -> dict[str, str]:
    """This process's SLURM job as owner tags; {} outside a job."""
    job = env.get("SLURM_JOB_ID", "")
    if not job.isdigit():
        return {}
    return {JOB: job, RESTARTS: env.get("SLURM_RESTART_COUNT", "0") or "0",
            CLUSTER: env.get("SLURM_CLUSTER_NAME", "")}


def _scontrol(*args: str) -> subprocess.CompletedProcess | None:
    program = shutil.which("scontrol")
    if program is None:
        return None
    try:
        return subprocess.run([program, *args], capture_output=True, text=True, timeout=TIMEOUT)
    except (OSError, subprocess.TimeoutExpired):
        return None


@functools.lru_cache(maxsize=8)
def cluster_name(conf: str | None) -> str | None:
    """The ClusterName of the controller that ``scontrol`` reaches with SLURM_CONF `conf` (None: no answer)."""
    proc = _scontrol("show", "config")
    if proc is None or proc.returncode != 0:
        return None
    for line in proc.stdout.splitlines():
        key, _, value = line.partition("=")
        if key.strip() == "ClusterName":
            return value.strip()
    return None


def fields(line: str) -> dict[str, str]:
    """``Key=Value`` words of ``scontrol show job -o`` (values with spaces are cut at the space: not used here)."""
    return dict(word.split("=", 1) for word in line.split() if "=" in word)


def job_gone(tags: dict[str, str]) -> bool | None:
    """True when SLURM says the job incarnation in `tags` has ended, False when it may still run, None when the
    run was not started in a SLURM job or SLURM cannot be asked (see the module doc)."""
    job = tags.get(JOB, "")
    if not job.isdigit():
        return None
    name = cluster_name(os.environ.get("SLURM_CONF"))
    if name is None or (tags.get(CLUSTER) and tags[CLUSTER] != name):
        return None
    proc = _scontrol("show", "job", "-o", job)
    if proc is None:
        return None
    if proc.returncode != 0:
        return True if "Invalid job id" in proc.stderr else None
    # the id an array keeps (its last task's) lists every task of the array: the job's own line is the one
    info = next((f for f in map(fields, proc.stdout.splitlines()) if f.get("JobId") == job), None)
    if info is None:
        return None
    if info.get("JobState") not in RUNNING_STATES:
        return True
    return info.get("Restarts", "0") != tags.get(RESTARTS, "0")
