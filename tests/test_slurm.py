"""Sweeps on a live single-node SLURM cluster (`python -m pipelines.cluster`) into the PostgreSQL-backed server.

The slow tests start the cluster through the command users run (``python -m pipelines.cluster up``, on free
ports, in a temporary folder), sweep with ``hydra/launcher=submitit_slurm`` (sbatch through submitit), and stop
it (``down``). They need Debian's slurm-wlm, slurmdbd, mariadb-server, munge and postgresql: when a program is
missing they install them with apt-get (as root), and skip, saying why, only when that fails. A job is held
mid-run on a marker file (tests/slurm_hook), never on timing. The fast tests check the refusal line and SLURM's
verdicts on a run's owner (a stand-in scontrol).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from conftest import free_port, run_pipeline, sweep_done

from qpp import tracking
from qpp.cluster import control
from qpp.tracking import lease, slurm

HOOK = Path(__file__).parent / "slurm_hook"
SAFETY = 900.0
"""Seconds any wait may last (a safety net: every wait is on a state, a file, a job, a process)."""


# ------------------------------------------------------------------------------------------------
# fast: the refusal line, and what SLURM says of a run's owner


def test_up_refuses_in_one_line_naming_the_install_command(monkeypatch, capsys, tmp_path):
    """A missing SLURM program: `pipelines.cluster up` prints one error line with the apt-get command, exit 2."""
    from pipelines import cluster as entry

    real = control.program
    monkeypatch.setattr(control, "program", lambda name: None if name == "slurmctld" else real(name))
    assert entry.main(["up", "--dir", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "slurmctld" in err[0] and control.INSTALL in err[0], err
    assert not (tmp_path / "c").exists()


FAKE_SCONTROL = """#!/bin/sh
# answers like scontrol: `show config` and `show job -o ID` from the files of this folder
here=$(dirname "$0")
if [ "$2" = config ]; then cat "$here/config"; exit 0; fi
if [ -f "$here/down" ]; then echo "slurm_load_jobs error: Unable to contact slurm controller" >&2; exit 1; fi
if [ -f "$here/job-$4" ]; then cat "$here/job-$4"; exit 0; fi
echo "slurm_load_jobs error: Invalid job id specified" >&2; exit 1
"""


@pytest.fixture
def fake_scontrol(tmp_path, monkeypatch):
    """A stand-in scontrol on PATH for cluster `qpp`; writes job 42's state and restart count."""
    folder = tmp_path / "bin"
    folder.mkdir()
    (folder / "scontrol").write_text(FAKE_SCONTROL)
    (folder / "scontrol").chmod(0o755)
    (folder / "config").write_text("Configuration data as of 2026-01-01T00:00:00\nClusterName             = qpp\n")
    monkeypatch.setenv("PATH", f"{folder}:{os.environ['PATH']}")
    slurm.cluster_name.cache_clear()

    def job(state: str | None, restarts: int = 0) -> Path:
        if state is not None:
            (folder / "job-42").write_text(f"JobId=42 JobName=train JobState={state} Reason=None Requeue=1 "
                                           f"Restarts={restarts} BatchFlag=1\n")
        return folder

    yield job
    slurm.cluster_name.cache_clear()


OWNER = {slurm.JOB: "42", slurm.RESTARTS: "0", slurm.CLUSTER: "qpp"}


@pytest.mark.parametrize(("state", "restarts", "gone"), [
    ("RUNNING", 0, False), ("SUSPENDED", 0, False), ("COMPLETING", 0, False),
    ("RUNNING", 1, True),     # requeued and started again: the incarnation that owned the run is gone
    ("PENDING", 1, True), ("CANCELLED", 0, True), ("NODE_FAIL", 0, True), ("PREEMPTED", 0, True),
    ("COMPLETED", 0, True), ("FAILED", 0, True), ("TIMEOUT", 0, True),
    (None, 0, True),          # SLURM no longer knows the job (ended longer ago than MinJobAge)
])
def test_slurm_verdict_on_the_owner_follows_the_job_state_and_restart_count(fake_scontrol, state, restarts, gone):
    """job_gone: gone once the owner's job left the running states or runs again as a later incarnation."""
    fake_scontrol(state, restarts)
    assert slurm.job_gone(OWNER) is gone


def test_slurm_cannot_tell_without_a_job_another_cluster_or_no_controller(fake_scontrol):
    """job_gone is None (the heartbeat decides) for a run outside SLURM, of another cluster, or no controller."""
    folder = fake_scontrol("CANCELLED")
    assert slurm.job_gone({}) is None
    assert slurm.job_gone({**OWNER, slurm.CLUSTER: "other"}) is None
    (folder / "down").touch()
    assert slurm.job_gone(OWNER) is None


def test_another_hosts_run_is_taken_over_at_once_when_slurm_says_its_job_ended(fake_scontrol, monkeypatch):
    """owner_gone: a fresh-heartbeat run of another host is gone when its SLURM job ended, alive while it runs."""
    now = time.time()
    monkeypatch.setenv("SLURM_JOB_ID", "42")
    monkeypatch.setenv("SLURM_CLUSTER_NAME", "qpp")
    monkeypatch.delenv("SLURM_RESTART_COUNT", raising=False)
    tags = {**lease.owner_tags(), lease.HOST: "node-7", lease.HEARTBEAT: f"{now:.0f}"}
    assert {k: tags[k] for k in OWNER} == OWNER
    fake_scontrol("RUNNING")
    assert not lease.owner_gone(tags, now=now)
    fake_scontrol("NODE_FAIL")
    assert lease.owner_gone(tags, now=now)


# ------------------------------------------------------------------------------------------------
# slow: a live cluster


PROGRAMS_INSTALL = control.INSTALL.split()


def _installed() -> str | None:
    """None when the cluster's programs are there (installing them with apt-get as root if needed), else why not."""
    if control.missing() is None:
        return None
    if os.geteuid() == 0 and shutil.which("apt-get"):
        env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
        install = [*PROGRAMS_INSTALL[:3], "-q", *PROGRAMS_INSTALL[3:]]
        for argv in (install, ["apt-get", "update", "-q"], install):
            subprocess.run(argv, env=env, capture_output=True, timeout=1800)
            if control.missing() is None:
                return None
    return control.missing()


@dataclass
class Cluster:
    """A running cluster of the test module."""

    folder: Path
    args: list[str]
    """The folder and port options of ``python -m pipelines.cluster``."""
    uri: str
    env: dict[str, str]
    """SLURM_CONF and the test hook's PYTHONPATH, for the sweeps."""
    node: str

    def cli(self, command: str) -> subprocess.CompletedProcess:
        """``python -m pipelines.cluster COMMAND`` with this cluster's folder and ports."""
        return subprocess.run([sys.executable, "-m", "pipelines.cluster", command, *self.args],
                              capture_output=True, text=True, timeout=SAFETY,
                              env={**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"})

    def slurm(self, *argv: str) -> str:
        proc = subprocess.run(list(argv), capture_output=True, text=True, timeout=60,
                              env={**os.environ, **self.env})
        assert proc.returncode == 0, proc.stderr
        return proc.stdout


@pytest.fixture(scope="module")
def cluster():
    """The single-node cluster and its MLflow server, started and stopped by ``python -m pipelines.cluster``."""
    why = _installed()
    if why:
        pytest.skip(f"SLURM cannot be installed here: {why}")
    folder = Path(tempfile.mkdtemp(prefix="qpp-slurm-"))
    folder.chmod(0o755)  # the server's folder inside must be readable by the postgres user
    ports = {"--port": free_port(), "--pg-port": free_port(), "--slurmctld-port": free_port(),
             "--slurmd-port": free_port(), "--slurmdbd-port": free_port(), "--mariadb-port": free_port()}
    args = ["--dir", str(folder / "cluster"), "--server-dir", str(folder / "pgserver"),
            *[x for k, v in ports.items() for x in (k, str(v))]]
    c = Cluster(folder, args, "", {}, "")
    try:
        up = c.cli("up")
        assert up.returncode == 0, up.stderr[-3000:]
        export = [x for x in up.stdout.splitlines() if x.startswith("export SLURM_CONF=")]
        assert len(export) == 1, up.stdout
        c.uri = f"http://127.0.0.1:{ports['--port']}"
        assert c.uri in up.stdout
        c.env = {"SLURM_CONF": export[0].split("=", 1)[1],
                 "PYTHONPATH": os.pathsep.join(filter(None, [str(HOOK), os.environ.get("PYTHONPATH")]))}
        c.node = json.loads((folder / "cluster" / "cluster.json").read_text())["node"]
        yield c
    finally:
        c.cli("down")
        shutil.rmtree(folder, ignore_errors=True)


def sweep_args(c: Cluster, experiment: str, seeds: str, sweep_dir: Path, *extra: str) -> list[str]:
    """The README's submitit_slurm sweep of table1 (a few seeds) into the cluster's server."""
    return ["-m", "experiment=table1", f"seed={seeds}", "tracking=postgres", f"tracking.uri={c.uri}",
            f"tracking.experiment={experiment}", "hydra/launcher=submitit_slurm", f"hydra.sweep.dir={sweep_dir}",
            *extra]


def runs_of(c: Cluster, experiment: str) -> list:
    client = tracking.client(c.uri)
    exp = client.get_experiment_by_name(experiment)
    return client.search_runs([exp.experiment_id], max_results=1000) if exp else []


def held_sweep(c: Cluster, args: list[str], marks: Path, cwd: Path, **env: str) -> subprocess.Popen:
    """A sweep in the background whose jobs of the seeds in `env['seeds']` wait mid-run for ``marks/go``."""
    seeds = env.pop("seeds")
    full = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", **c.env, "QPP_TEST_BLOCK": f"{marks}:{seeds}", **env}
    for var in ("HYDRA_FULL_ERROR", "QPP_PROGRESS", "QPP_ARGV"):
        full.pop(var, None)
    return subprocess.Popen([sys.executable, "-m", "pipelines.train", *args], cwd=cwd, env=full,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for(what: str, check, proc: subprocess.Popen | None = None):
    """Poll `check` until it returns something true (returned); a sweep that ends first fails the test."""
    deadline = time.monotonic() + SAFETY
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the sweep ended before {what}: {proc.stderr.read()[-3000:]}")
        time.sleep(0.5)
    raise AssertionError(f"no {what} within {SAFETY:g} s")


def waiting(marks: Path, seed: int, restarts: int, proc=None) -> dict:
    """The held job's pid and SLURM job id once it waits mid-run."""
    path = marks / f"waiting-s{seed}-r{restarts}"
    wait_for(path.name, path.exists, proc)
    return json.loads(path.read_text())


def job_state(c: Cluster, job: str) -> str:
    """The job's state as squeue says it ('' when squeue no longer lists it)."""
    return c.slurm("squeue", "-h", "-j", job, "-o", "%T").strip() if job else ""


def finished_once_per_key(runs: list) -> dict[str, int]:
    """FINISHED runs per run key."""
    keys: dict[str, int] = {}
    for r in runs:
        keys.setdefault(r.data.tags["qpp.run_key"], 0)
        keys[r.data.tags["qpp.run_key"]] += r.info.status == "FINISHED"
    return keys


@pytest.mark.slow
def test_readme_sweep_runs_as_slurm_jobs_one_finished_run_each_and_the_report_reads_the_server(cluster, tmp_path):
    """The README's commands: a submitit_slurm sweep of table1 (3 seeds) runs 6 SLURM jobs (sacct: COMPLETED),
    each with exactly one FINISHED run in the server; the report over the server's store is written."""
    proc = run_pipeline(sweep_args(cluster, "table1", "0,1,2", tmp_path / "sw"), cwd=tmp_path, timeout=SAFETY,
                        env=cluster.env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = runs_of(cluster, "table1")
    assert len(runs) == 6 and {r.info.status for r in runs} == {"FINISHED"}
    assert sorted(finished_once_per_key(runs).values()) == [1] * 6
    jobs = {r.data.tags[slurm.JOB] for r in runs}
    assert len(jobs) == 6
    states = dict(line.split("|")[:2] for line in cluster.slurm(
        "sacct", "-n", "-X", "-P", "-o", "JobIDRaw,State", "-j", ",".join(sorted(jobs))).split())
    assert states == {j: "COMPLETED" for j in jobs}
    report = run_pipeline([f"tracking.uri={cluster.uri}", f"report.out={tmp_path / 'report'}",
                           "report.bootstrap=200"], cwd=tmp_path, timeout=SAFETY,
                          code="import sys; from pipelines.report import cli; sys.exit(cli())")
    assert report.returncode == 0, report.stderr[-3000:]
    assert "Table 1" in (tmp_path / "report" / "REPORT.md").read_text()


@pytest.mark.slow
def test_a_job_cancelled_mid_run_and_the_sweep_rerun_completes_with_no_duplicate(cluster, tmp_path):
    """scancel of a job held mid-run: its run ends KILLED; the same sweep again runs it once, no key twice FINISHED."""
    marks = tmp_path / "marks"
    marks.mkdir()
    def args(folder: str) -> list[str]:
        return sweep_args(cluster, "slurm_scancel", "0,1", tmp_path / folder, "algorithm=q")

    sweep = held_sweep(cluster, args("sw1"), marks, tmp_path, seeds="1")
    held = waiting(marks, 1, 0, sweep)
    cluster.slurm("scancel", held["job"])
    sweep.wait(timeout=SAFETY)
    (marks / "go").touch()
    again = run_pipeline(args("sw2"), cwd=tmp_path, timeout=SAFETY, env=cluster.env)
    assert again.returncode == 0 and sweep_done(again.stderr)["run"] == 1, again.stderr[-3000:]
    runs = runs_of(cluster, "slurm_scancel")
    assert sorted(finished_once_per_key(runs).values()) == [1, 1]
    cancelled = [r for r in runs if r.data.tags.get(slurm.JOB) == held["id"]]
    assert [r.info.status for r in cancelled] == ["KILLED"]
    assert "RUNNING" not in {r.info.status for r in runs}


@pytest.mark.slow
def test_a_job_requeued_by_slurm_keeps_exactly_one_finished_run(cluster, tmp_path):
    """scontrol requeue of a job held mid-run: SLURM starts it again (restart 1), which runs the key afresh; in the
    end one FINISHED run (of restart 1) and the first start's run KILLED."""
    marks = tmp_path / "marks"
    marks.mkdir()
    sweep = held_sweep(cluster, sweep_args(cluster, "slurm_requeue", "1", tmp_path / "sw", "algorithm=q"), marks,
                       tmp_path, seeds="1")
    first = waiting(marks, 1, 0, sweep)
    cluster.slurm("scontrol", "requeue", first["job"])
    second = waiting(marks, 1, 1, sweep)
    assert second["id"] == first["id"] and second["pid"] != first["pid"]
    (marks / "go").touch()
    out, err = sweep.communicate(timeout=SAFETY)
    assert sweep.returncode == 0, err[-3000:]
    runs = runs_of(cluster, "slurm_requeue")
    assert sorted((r.info.status, r.data.tags[slurm.RESTARTS]) for r in runs) == [("FINISHED", "1"), ("KILLED", "0")]


@pytest.mark.slow
def test_a_node_going_down_leaves_no_running_run_a_rerun_cannot_take_over(cluster, tmp_path, monkeypatch):
    """scontrol update state=down under a job held mid-run that ignores SIGTERM (SLURM SIGKILLs it, as a dying
    node leaves it): its run stays RUNNING, and SLURM already says its owner is gone, also to another host,
    heartbeat fresh; once the node is back (``up``), the same sweep takes the run over and runs the key once."""
    marks = tmp_path / "marks"
    marks.mkdir()
    def args(folder: str) -> list[str]:
        return sweep_args(cluster, "slurm_node_down", "1", tmp_path / folder, "algorithm=q")

    sweep = held_sweep(cluster, args("sw1"), marks, tmp_path, seeds="1", QPP_TEST_IGNORE_TERM="1")
    held = waiting(marks, 1, 0, sweep)
    try:
        cluster.slurm("scontrol", "update", f"nodename={cluster.node}", "state=down", "reason=qpp-test")
        wait_for("the held job's end", lambda: not lease.pid_alive(held["pid"])
                 and job_state(cluster, held["job"]) != "RUNNING")
        (stale,) = runs_of(cluster, "slurm_node_down")
        assert stale.info.status == "RUNNING"
        tags = stale.data.tags
        assert time.time() - float(tags[lease.HEARTBEAT]) < lease.STALE_AFTER
        monkeypatch.setenv("SLURM_CONF", cluster.env["SLURM_CONF"])
        slurm.cluster_name.cache_clear()
        assert slurm.job_gone(tags) is True
        assert lease.owner_gone(tags, host="another-node")
    finally:
        slurm.cluster_name.cache_clear()
        sweep.kill()  # the launching process dies too (no Ctrl-C clean-up), and its requeued job is cancelled
        sweep.wait(timeout=SAFETY)
        subprocess.run(["scancel", held["job"]], env={**os.environ, **cluster.env}, capture_output=True)
    up = cluster.cli("up")  # returns the node to service
    assert up.returncode == 0, up.stderr[-3000:]
    (marks / "go").touch()
    again = run_pipeline(args("sw2"), cwd=tmp_path, timeout=SAFETY, env=cluster.env)
    assert again.returncode == 0 and sweep_done(again.stderr)["run"] == 1, again.stderr[-3000:]
    runs = {r.info.run_id: r for r in runs_of(cluster, "slurm_node_down")}
    assert runs[stale.info.run_id].info.status == "KILLED"
    assert runs[stale.info.run_id].data.tags[lease.schema.ERROR] == lease.STALE_REASON
    assert sorted(r.info.status for r in runs.values()) == ["FINISHED", "KILLED"]


def processes_of(folder: Path) -> list[int]:
    """Pids of live processes whose command line or environment names `folder` (its daemons, jobs, steps)."""
    found = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit() and int(proc.name) != os.getpid() and control.d.ours(int(proc.name), folder):
            found.append(int(proc.name))
    return found


@pytest.mark.slow
def test_up_twice_is_fine_and_down_leaves_no_daemon(cluster):
    """`up` on a running cluster keeps its daemons (same pids); `down` leaves no process of the cluster folder."""
    folder = cluster.folder / "cluster"
    before = control.status(folder)
    assert before.up, before
    again = cluster.cli("up")
    assert again.returncode == 0, again.stderr[-3000:]
    assert control.status(folder).pids == before.pids
    down = cluster.cli("down")
    assert down.returncode == 0, down.stderr[-3000:]
    assert processes_of(folder) == [] and processes_of(cluster.folder / "pgserver") == []
    assert not any(control.status(folder).pids.values())
