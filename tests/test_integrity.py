"""Integrity: values checked before the first job, unique sweep folders, no secrets in any file,
run ownership (leases), crash-safe stores.

Every fault is made real: runs and sweeps go through ``python -m pipelines.train`` in subprocesses, as a user
runs them, into temporary SQLite stores (or a real MLflow server on 127.0.0.1); processes are killed with real
signals.
"""

from __future__ import annotations

import os
import signal
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import (CONF_DIR, all_runs, compose_config, free_port, run_pipeline, start_mlflow_server,
                      stop_mlflow_server, sweep_done)
from qpp.run import check_config, prepare
from qpp import tracking
from qpp.config import ConfigError

TINY = ["experiment=table2", "seed=0", "train.max_episodes=120"]
"""A two-job sweep: table2's presets (q, sspfq), seed 0, 120 episodes at most."""


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    """The single ``error: `` line of a refused command (asserted: exactly one error line, no traceback)."""
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr + proc.stdout
    return errors[0]


# --------------------------------------------------------------------------------------------------
# break 8: every value checked before the first job


@pytest.mark.parametrize("override", [
    "algorithm.rewards.goal=nan", "algorithm.rewards.move=-inf", "algorithm.apf.C_sc=nan", "algorithm.apf.d_0=inf",
    "algorithm.epsilon.f_e=nan", "algorithm.alpha=nan", "algorithm.distance_reward.k_d=inf",
])
def test_a_non_finite_float_anywhere_in_the_config_is_refused(override):
    """NaN and infinities are refused, naming the key (they gave FINISHED runs with NaN Q tables)."""
    key = override.split("=")[0]
    with pytest.raises(ConfigError, match=rf"^config key {re.escape(key)}=.*must be a finite number"):
        prepare(compose_config([override]))


@pytest.mark.parametrize("override,key", [
    ("train.max_episodes=100000000000", "train.max_episodes"), ("train.max_steps=1000000000000", "train.max_steps"),
    ("train.max_total_steps=9223372036854775807", "train.max_total_steps"),
])
def test_episodes_and_steps_beyond_memory_or_int64_are_refused(override, key):
    """Upper bounds on episodes and steps: a config error naming the key, not a traceback and a FAILED run."""
    with pytest.raises(ConfigError, match=rf"^config key {re.escape(key)}=\d+: must be in \[1, "):
        prepare(compose_config([override]))
    # the bounds themselves pass
    from qpp.config import MAX_EPISODES, MAX_STEPS

    check_config(compose_config([f"train.max_episodes={MAX_EPISODES}", f"train.max_steps={MAX_STEPS}"]))


def test_absurd_episodes_on_the_command_line_are_one_line_exit_2_and_no_run(tmp_path):
    uri = f"sqlite:///{tmp_path}/s.db"
    proc = run_pipeline(["train.max_episodes=100000000000", f"tracking.uri={uri}"], cwd=tmp_path, timeout=120)
    assert proc.returncode == 2
    assert "train.max_episodes=100000000000" in one_error_line(proc)
    assert all_runs(uri) == []


@pytest.mark.parametrize("sweep,needle", [
    (["seed=0,1", "algorithm.alpha=0.5,7"], "algorithm.alpha=7.0: must be in (0, 1]"),
    pytest.param(["seed=0", "algorithm.rewards.goal=10,nan"], "algorithm.rewards.goal=nan: must be a finite number",
                 marks=pytest.mark.slow),
    pytest.param(["seed=0", "map=env1,movingai"], "got none; e.g. map.file=PATH.map", marks=pytest.mark.slow),
], ids=["range", "finite", "map"])
def test_an_error_only_in_the_last_job_of_a_sweep_runs_no_job(sweep, needle, tmp_path):
    """The whole sweep is checked up front (ranges, finite values, maps): exit 2, one error line, no run."""
    uri = f"sqlite:///{tmp_path}/s.db"
    proc = run_pipeline(["-m", *sweep, "train.max_episodes=20", f"tracking.uri={uri}",
                         f"hydra.sweep.dir={tmp_path / 'sw'}"], cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert needle in one_error_line(proc)
    assert all_runs(uri) == []
    assert not (tmp_path / "sw" / ".qpp_jobs").exists() or not list((tmp_path / "sw" / ".qpp_jobs").iterdir())


# --------------------------------------------------------------------------------------------------
# break 6: unique sweep folders


def _sweep_dir(overrides=()) -> str:
    return str(compose_config(list(overrides), return_hydra_config=True).hydra.sweep.dir)


EXPERIMENTS = sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml"))


@pytest.mark.parametrize("experiment", [None, *EXPERIMENTS])
def test_sweeps_started_in_the_same_second_get_different_folders(experiment):
    """Time to the microsecond plus pid and a random part, for a plain sweep and every experiment's: two sweeps
    never share a folder."""
    overrides = [f"experiment={experiment}"] if experiment else []
    first, second = _sweep_dir(overrides), _sweep_dir(overrides)
    assert first != second
    pattern = r"outputs/sweeps/\d{4}-\d\d-\d\d_\d\d-\d\d-\d\d-\d{6}_p(\d+)-[0-9a-f]{4}"
    match = re.fullmatch(pattern, first)
    assert match and int(match.group(1)) == os.getpid(), first


@pytest.mark.slow
def test_every_job_of_a_parallel_sweep_shares_the_launching_process_folder(tmp_path):
    """The suffix is the launching process's: joblib workers put their jobs into the sweep's one folder."""
    uri = f"sqlite:///{tmp_path}/s.db"
    proc = run_pipeline(["-m", *TINY, "train.max_episodes=20", f"tracking.uri={uri}", "hydra/launcher=joblib",
                         "hydra.launcher.n_jobs=2"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (sweep,) = (tmp_path / "outputs" / "sweeps").iterdir()
    assert sorted(p.name for p in (sweep / ".qpp_jobs").iterdir()) == ["0.json", "1.json"]
    assert {Path(r.data.tags["qpp.output_dir"]).parent for r in all_runs(uri)} == {sweep}


# --------------------------------------------------------------------------------------------------
# break 7: no secrets anywhere


def test_scrub_removes_user_info_of_every_uri():
    assert tracking.scrub("x http://alice:hunter2@127.0.0.1:5/a y https://bob@h/ z") == "x http://127.0.0.1:5/a y https://h/ z"
    assert tracking.scrub("postgresql://u:p%40ss@db:5432/mlflow") == "postgresql://db:5432/mlflow"
    assert tracking.scrub("sqlite:////tmp/a@b/mlflow.db") == "sqlite:////tmp/a@b/mlflow.db"  # a path, not user info


def test_credentials_on_the_command_line_move_to_mlflow_environment(monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_USERNAME", raising=False)
    monkeypatch.delenv("MLFLOW_TRACKING_PASSWORD", raising=False)
    args = tracking.take_credentials(["-m", "tracking.uri=http://alice:hunter%32@127.0.0.1:5000", "seed=1"])
    assert args == ["-m", "tracking.uri=http://127.0.0.1:5000", "seed=1"]
    assert os.environ["MLFLOW_TRACKING_USERNAME"] == "alice" and os.environ["MLFLOW_TRACKING_PASSWORD"] == "hunter2"


def _files_holding(root: Path, secret: bytes) -> list[Path]:
    return [p for p in root.rglob("*") if p.is_file() and secret in p.read_bytes()]


def test_an_unreachable_server_with_credentials_names_no_password(tmp_path):
    proc = run_pipeline(["tracking.uri=http://alice:hunter2@127.0.0.1:9"], cwd=tmp_path, timeout=60)
    assert proc.returncode == 2
    line = one_error_line(proc)
    assert "hunter2" not in proc.stderr + proc.stdout and "http://127.0.0.1:9" in line
    assert _files_holding(tmp_path, b"hunter2") == []


@pytest.mark.slow
def test_no_file_a_run_a_sweep_and_a_report_write_holds_the_password(tmp_path):
    """tracking.uri with user:password: the password is in no param, artifact, summary, Hydra file, store or
    report (every file under the test's folder is searched, the server's store and artifacts included)."""
    port = free_port()
    server = start_mlflow_server(tmp_path, port)
    uri = f"http://alice:hunter2@127.0.0.1:{port}"
    try:
        single = run_pipeline(["train.max_episodes=20", f"tracking.uri={uri}"], cwd=tmp_path, timeout=300)
        assert single.returncode == 0, single.stderr[-3000:]
        sweep = run_pipeline(["-m", *TINY, "train.max_episodes=20", f"tracking.uri={uri}"], cwd=tmp_path,
                             timeout=300)
        assert sweep.returncode == 0, sweep.stderr[-3000:]
        report = run_pipeline([f"tracking.uri={uri}", f"report.out={tmp_path / 'report'}"], cwd=tmp_path,
                              code="import sys; from pipelines.report import cli; sys.exit(cli())", timeout=300)
        assert report.returncode == 0, report.stderr[-3000:]
        c = tracking.client(f"http://127.0.0.1:{port}")
        runs = c.search_runs([e.experiment_id for e in c.search_experiments()])
        assert len(runs) == 3
        assert all(r.data.params["tracking.uri"] == f"http://127.0.0.1:{port}" for r in runs)
    finally:
        stop_mlflow_server(server)
    outputs = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert any(p.endswith(".hydra/config.yaml") for p in outputs) and any("summary.json" in p for p in outputs)
    assert any(p.endswith("command.txt") for p in outputs) and any(p.endswith("REPORT.md") for p in outputs)
    for proc in (single, sweep, report):
        assert "hunter2" not in proc.stderr + proc.stdout
    assert _files_holding(tmp_path, b"hunter2") == []


# --------------------------------------------------------------------------------------------------
# breaks 1 and 2: run ownership


from qpp.tracking import lease  # noqa: E402

LONG = ["map=maze-32-32-2", "algorithm.epsilon.schedule=constant", "algorithm.epsilon.initial=1.0",
        "train.max_steps=50000", "convergence.stop=false"]
"""A q run that explores at random for every episode (a few seconds for a few thousand episodes)."""


def test_owner_gone_only_when_provably_gone():
    """Same host: the pid dead, or reused by a process started at another time; another host: no heartbeat for
    STALE_AFTER seconds; a run without owner tags (an older qpp) counts as gone."""
    me = lease.owner_tags()
    assert not lease.owner_gone(me)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    assert lease.owner_gone({**me, lease.PID: str(dead.pid)})
    assert lease.owner_gone({**me, lease.STARTED: me[lease.STARTED] + "0"})  # the pid reused by another process
    now = time.time()
    other = {**me, lease.HOST: "elsewhere", lease.HEARTBEAT: f"{now - 10:.0f}"}
    assert not lease.owner_gone(other, now=now)
    assert lease.owner_gone({**other, lease.HEARTBEAT: f"{now - lease.STALE_AFTER - 1:.0f}"}, now=now)
    assert lease.owner_gone({})
    assert me[lease.STARTED] == lease.process_start(os.getpid()) and me[lease.STARTED]


def test_a_held_run_key_is_released_when_its_holder_is_killed(tmp_path):
    """hold_key: a second holder waits while the first lives, and gets the key once the first is SIGKILLed."""
    db, key = tmp_path / "mlflow.db", "c" * 64
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from pathlib import Path; from qpp.tracking import lease\n"
         f"with lease.hold_key(Path({str(db)!r}), {key!r}):\n    print('held', flush=True); time.sleep(600)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        said, got = [], []
        import threading

        def take():
            with lease.hold_key(db, key, say=said.append):
                got.append(time.monotonic())

        t = threading.Thread(target=take, daemon=True)
        t.start()
        time.sleep(1.0)
        assert not got and len(said) == 1 and f"pid {holder.pid}" in said[0]
        killed_at = time.monotonic()
        holder.kill()
        t.join(timeout=30)
        assert got and got[0] >= killed_at
    finally:
        holder.kill()
        holder.wait()


def test_a_stale_running_run_is_killed_and_a_live_one_on_a_server_is_waited_for(tmp_store):
    """claim(): a RUNNING run whose owner is dead ends KILLED; one whose owner lives (a server, not exclusive) is
    waited for until it ends; then a FINISHED run means skip."""
    eid = tracking.ensure_experiment(tmp_store, "claim")
    c = tracking.client(tmp_store)
    key = "d" * 64
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = c.create_run(eid, tags={"qpp.run_key": key, **lease.owner_tags(), lease.PID: str(dead.pid)}).info.run_id
    live = c.create_run(eid, tags={"qpp.run_key": key, **lease.owner_tags()}).info.run_id
    waits = []

    def finish_live(message):
        waits.append(message)
        c.set_terminated(live, "FINISHED")  # the live owner finishes while the claimant waits

    done, run = lease.claim(c, eid, key, lambda: pytest.fail("must not create"), rerun=False, exclusive=False,
                            say=finish_live, wait=0.01)
    assert run is None and done.info.run_id == live and len(waits) == 1 and live in waits[0]
    assert c.get_run(stale).info.status == "KILLED" and c.get_run(stale).data.tags["qpp.error"] == lease.STALE_REASON


def test_a_run_ended_by_another_process_is_never_set_back_to_finished(compose, tmp_store, tmp_path, monkeypatch):
    """If another process marks a run KILLED while it trains, the run stays KILLED and the outcome says so."""
    import qpp.run.job as J

    real = J.train_and_log

    def execute(run, *a, **k):
        summary = real(run, *a, **k)
        run.client.set_terminated(run.run_id, "KILLED")  # what an older qpp's restart did to live runs
        return summary

    monkeypatch.setattr(J, "train_and_log", execute)
    cfg = compose(["train.max_episodes=20", f"tracking.uri={tmp_store}"])
    outcome = J.run_job(cfg, output_dir=tmp_path / "job")
    assert outcome["status"] == "KILLED" and "not set FINISHED" in outcome["error"]
    (run,) = all_runs(tmp_store)
    assert run.info.status == "KILLED"
    assert run.data.tags[lease.PID] == str(os.getpid()) and run.data.tags[lease.HOST]


def _popen(args, cwd, **kw):
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}
    for var in ("HYDRA_FULL_ERROR", "QPP_PROGRESS", "QPP_ARGV"):
        env.pop(var, None)
    return subprocess.Popen([sys.executable, "-m", "pipelines.train", *args], cwd=cwd, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, **kw)


def _wait_running(uri, n, proc, timeout=300):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        running = [r for r in all_runs(uri) if r.info.status == "RUNNING"]
        if len(running) >= n:
            return running
        time.sleep(0.1)
    raise AssertionError(f"never saw {n} RUNNING runs: {proc.stderr.read()[-3000:] if proc.poll() is not None else ''}")


def _one_finished_per_key(uri, jobs):
    runs = all_runs(uri)
    finished = [r.data.tags["qpp.run_key"] for r in runs if r.info.status == "FINISHED"]
    assert len(finished) == jobs and len(set(finished)) == jobs, [(r.info.status, r.data.tags["qpp.seed"]) for r in runs]
    assert not [r for r in runs if r.info.status == "RUNNING"]
    return runs


@pytest.mark.slow
def test_killing_the_parent_of_a_joblib_sweep_and_rerunning_at_once_duplicates_nothing(tmp_path):
    """Break 1: SIGKILL the launching process while two loky workers train, rerun at once: the orphans end
    their runs KILLED and exit (they never set them FINISHED), the rerun waits for their keys; exactly one
    FINISHED run per job."""
    uri = f"sqlite:///{tmp_path}/s.db"
    tracking.ensure_experiment(uri, "default")
    args = ["-m", "seed=0,1,2,3", *LONG, "train.max_episodes=3000", f"tracking.uri={uri}", "hydra/launcher=joblib",
            "hydra.launcher.n_jobs=2"]
    proc = _popen([*args, f"hydra.sweep.dir={tmp_path / 'a'}"], tmp_path)
    running = _wait_running(uri, 2, proc)
    proc.kill()
    proc.wait()
    orphans = [int(r.data.tags[lease.PID]) for r in running]
    assert any(lease.pid_alive(pid) for pid in orphans), "the workers died with their parent by themselves"
    again = run_pipeline([*args, f"hydra.sweep.dir={tmp_path / 'b'}"], cwd=tmp_path, timeout=900)
    assert again.returncode == 0, again.stderr[-3000:]
    runs = _one_finished_per_key(uri, 4)
    for r in running:
        now = [x for x in runs if x.info.run_id == r.info.run_id][0]
        assert now.info.status in ("KILLED", "FINISHED")
        if now.info.status == "KILLED":
            assert "the launching process died" in now.data.tags["qpp.error"]
    deadline = time.monotonic() + 60
    while any(lease.pid_alive(pid) for pid in orphans) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(lease.pid_alive(pid) for pid in orphans)


@pytest.mark.slow
def test_two_identical_sweeps_started_at_once_run_each_job_once(tmp_path):
    """Break 2: the same sweep twice at once into one store: 3 FINISHED runs for 3 jobs (the second sweep waits
    for each key the first holds, then skips it), and each sweep has its own folder (break 6)."""
    uri = f"sqlite:///{tmp_path}/s.db"
    tracking.ensure_experiment(uri, "table1")
    args = ["-m", "experiment=table1", "algorithm=q", "seed=0,1,2", *LONG, "train.max_episodes=1500",
            f"tracking.uri={uri}"]
    first, second = _popen(args, tmp_path), _popen(args, tmp_path)
    errs = [p.communicate(timeout=900)[1] for p in (first, second)]
    assert first.returncode == 0 and second.returncode == 0, errs
    _one_finished_per_key(uri, 3)
    assert len(list((tmp_path / "outputs" / "sweeps").iterdir())) == 2
    done = [sweep_done(e) for e in errs]
    assert sum(d["skipped"] for d in done) == 3 and sum(d["run"] for d in done) == 3, errs


@pytest.mark.slow
def test_the_same_job_twice_in_one_joblib_sweep_runs_once(tmp_path):
    uri = f"sqlite:///{tmp_path}/s.db"
    proc = run_pipeline(["-m", "seed=0,0", *LONG, "train.max_episodes=500", f"tracking.uri={uri}",
                         "hydra/launcher=joblib", "hydra.launcher.n_jobs=2"], cwd=tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert sweep_done(proc.stderr) == {"jobs": 2, "run": 1, "skipped": 1, "failed": 0}
    _one_finished_per_key(uri, 1)


@pytest.mark.slow
def test_ctrl_c_on_a_joblib_sweep_leaves_no_running_run(tmp_path):
    """Break 9: Ctrl-C (SIGINT to the terminal's process group) while two loky workers train: no run is left
    RUNNING, each is KILLED."""
    uri = f"sqlite:///{tmp_path}/s.db"
    tracking.ensure_experiment(uri, "default")
    proc = _popen(["-m", "seed=0,1,2,3", *LONG, "train.max_episodes=3000", f"tracking.uri={uri}",
                   "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={tmp_path / 'a'}"], tmp_path,
                  start_new_session=True)
    _wait_running(uri, 2, proc)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err[-3000:]
    runs = all_runs(uri)
    assert runs and not [r for r in runs if r.info.status == "RUNNING"], [r.info.status for r in runs]
    assert {r.info.status for r in runs} <= {"KILLED", "FINISHED"}


# --------------------------------------------------------------------------------------------------
# break 3 and 9: crash-safe store creation; corrupt, half-created and foreign stores


import sqlite3  # noqa: E402
import random  # noqa: E402

from qpp.tracking import store as qstore  # noqa: E402

CREATE = ("import sys, time\nimport mlflow\nfrom qpp import tracking\nprint('imported', flush=True)\n"
          "tracking.ensure_experiment(sys.argv[1], 'x')\nprint('created', flush=True)\n")
"""A process that creates a new store (the schema and an experiment)."""


def _usable(uri: str) -> None:
    """ensure_experiment, a run with a param, a metric and FINISHED: the store works."""
    tracking.forget()
    eid = tracking.ensure_experiment(uri, "after")
    c = tracking.client(uri)
    run = c.create_run(eid).info.run_id
    c.log_param(run, "a", "1")
    c.log_metric(run, "m", 2.0)
    c.set_terminated(run, "FINISHED")
    assert c.get_run(run).info.status == "FINISHED" and c.get_run(run).data.metrics == {"m": 2.0}


def _kill_during_creation(tmp_path: Path, tries: int) -> list[str]:
    """Start `tries` store creations, each SIGKILLed at a random moment of its schema creation (the first at
    once, as it starts: before the rename however fast or slow the machine is); after each, the store must work.
    Returns what each try left at the store's path."""
    first = tmp_path / "timing.db"
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-c", CREATE, f"sqlite:///{first}"], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "imported"
    t1 = time.monotonic()
    assert proc.stdout.readline().strip() == "created"
    proc.wait()
    span = time.monotonic() - t1
    assert span > 0 and t1 > t0
    rng = random.Random(13)
    left = []
    for i in range(tries):
        db = tmp_path / f"s{i}" / "mlflow.db"
        proc = subprocess.Popen([sys.executable, "-c", CREATE, f"sqlite:///{db}"], stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "imported"
        time.sleep(rng.uniform(0.0, span) if i else 0.0)
        proc.kill()
        proc.wait()
        left.append("store" if db.exists() else "nothing")
        _usable(f"sqlite:///{db}")
        assert not list(db.parent.glob(f".{db.name}{qstore.TMP_MARK}*"))
    return left


def test_a_store_killed_during_its_creation_always_works_afterwards(tmp_path):
    """Break 3 (fast variant): 3 SIGKILLs at random moments of a new store's creation; every later run works."""
    _kill_during_creation(tmp_path, 3)


@pytest.mark.slow
def test_twenty_kills_during_store_creation_never_brick_a_store(tmp_path):
    """Break 3: 20 SIGKILLs at random moments of a new store's creation; every later run works."""
    left = _kill_during_creation(tmp_path, 20)
    assert left[0] == "nothing"  # the kill at once landed before the rename


def _store_with_runs(tmp_path: Path, runs: int) -> tuple[str, Path]:
    db = tmp_path / "st" / "mlflow.db"
    uri = f"sqlite:///{db}"
    eid = tracking.ensure_experiment(uri, "table2")
    c = tracking.client(uri)
    for _ in range(runs):
        c.set_terminated(c.create_run(eid).info.run_id, "FINISHED")
    tracking.forget()
    return uri, db


def _sql(db: Path, *statements: str) -> None:
    con = sqlite3.connect(db)
    for s in statements:
        con.execute(s)
    con.commit()
    con.close()


def _sweep_refused(uri: str, tmp_path: Path) -> str:
    proc = run_pipeline(["-m", *TINY, "train.max_episodes=20", f"tracking.uri={uri}",
                         f"hydra.sweep.dir={tmp_path / 'sw'}"], cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-3000:]
    line = one_error_line(proc)
    assert not (tmp_path / "sw" / ".qpp_jobs").exists() or not list((tmp_path / "sw" / ".qpp_jobs").iterdir())
    return line


def test_a_half_migrated_store_with_runs_is_refused_once_with_how_to_recover(tmp_path):
    uri, db = _store_with_runs(tmp_path, 2)
    _sql(db, "CREATE TABLE _alembic_tmp_runs (x INTEGER)")
    line = _sweep_refused(uri, tmp_path)
    assert "half-created or half-migrated" in line and "2 runs" in line and "mlflow db upgrade" in line
    assert sqlite3.connect(db).execute("SELECT count(*) FROM runs").fetchone()[0] == 2


def test_a_store_of_another_mlflow_schema_is_refused_once_before_any_job(tmp_path):
    uri, db = _store_with_runs(tmp_path, 1)
    _sql(db, "UPDATE alembic_version SET version_num = '0123456789ab'")
    line = _sweep_refused(uri, tmp_path)
    assert "schema revision 0123456789ab" in line and qstore.head_revision() in line


def test_a_corrupt_store_is_refused_once_before_any_job(tmp_path):
    """PRAGMA quick_check failing (a page of the runs table overwritten): one line, exit 2, no job."""
    uri, db = _store_with_runs(tmp_path, 30)
    con = sqlite3.connect(db)
    root = con.execute("SELECT rootpage FROM sqlite_master WHERE name = 'runs'").fetchone()[0]
    page = con.execute("PRAGMA page_size").fetchone()[0]
    con.close()
    with open(db, "r+b") as fh:
        fh.seek((root - 1) * page + 8)
        fh.write(b"\xff" * 64)
    line = _sweep_refused(uri, tmp_path)
    assert "is corrupt (" in line and "mv " in line


# --------------------------------------------------------------------------------------------------
# break 9: a locked store is waited for; a copied store says where its artifacts go


def test_a_store_locked_by_another_process_for_over_5_s_is_waited_for(compose, tmp_store, tmp_path):
    """A process holding the SQLite write lock for 7 s (SQLite's default wait is 5 s): the job waits, FINISHED."""
    tracking.ensure_experiment(tmp_store, "default")
    db = tracking.sqlite_path(tmp_store)
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sqlite3, sys, time\n"
         f"con = sqlite3.connect({str(db)!r}, isolation_level=None)\ncon.execute('BEGIN EXCLUSIVE')\n"
         "print('locked', flush=True)\ntime.sleep(7)\ncon.execute('COMMIT')\n"], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        from qpp.run import run_job

        t0 = time.monotonic()
        outcome = run_job(compose(["train.max_episodes=20", f"tracking.uri={tmp_store}"]), output_dir=tmp_path / "j")
        assert outcome["status"] == "FINISHED"
        assert time.monotonic() - t0 > 1.0  # it did wait
    finally:
        holder.kill()
        holder.wait()
    assert [r.info.status for r in all_runs(tmp_store)] == ["FINISHED"]


def test_a_copied_store_warns_where_its_artifacts_go(tmp_path):
    """A store copied to another folder keeps its experiments' absolute artifact locations: a sweep into the
    copy says, in a warning line, that its runs write into the original's mlartifacts/."""
    import shutil

    first = tmp_path / "a" / "mlflow.db"
    tracking.ensure_experiment(f"sqlite:///{first}", "table2")
    copy = tmp_path / "b" / "mlflow.db"
    copy.parent.mkdir()
    shutil.copyfile(first, copy)
    proc = run_pipeline(["-m", *TINY, "train.max_episodes=20", f"tracking.uri=sqlite:///{copy}",
                         f"hydra.sweep.dir={tmp_path / 'sw'}"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    warnings = [line for line in proc.stderr.splitlines() if line.startswith("warning: ") and "artifacts" in line]
    assert len(warnings) == 1 and str(tmp_path / "a" / "mlartifacts" / "table2") in warnings[0]
    assert tracking.foreign_artifacts(f"sqlite:///{first}", "table2",
                                      (tmp_path / "a" / "mlartifacts" / "table2").as_uri()) is None


def test_a_store_left_with_a_hot_journal_by_a_killed_writer_is_recovered_not_refused(tmp_path):
    """A process SIGKILLed in the middle of a write transaction leaves a hot journal: the check rolls it back
    (a read-only look could not) and the store works."""
    uri, db = _store_with_runs(tmp_path, 1)
    writer = subprocess.Popen(
        [sys.executable, "-c", "import sqlite3, time\n"
         f"con = sqlite3.connect({str(db)!r}, isolation_level=None)\ncon.execute('PRAGMA cache_size=5')\n"
         "con.execute('BEGIN')\nfor i in range(20000):\n"
         "    con.execute('INSERT INTO experiment_tags (key, value, experiment_id) VALUES (?, ?, 0)', (f'k{i}', 'v'))\n"
         "print('dirty', flush=True)\ntime.sleep(600)\n"], stdout=subprocess.PIPE, text=True)
    assert writer.stdout.readline().strip() == "dirty"
    writer.kill()
    writer.wait()
    assert Path(f"{db}-journal").stat().st_size > 0
    tracking.check_store(uri)
    _usable(uri)
    assert len(all_runs(uri)) == 2


def test_only_file_uris_and_plain_paths_are_local_artifact_folders(tmp_path):
    """local_folder: file:// and plain paths are folders; a server's mlflow-artifacts:/1 and s3:// are not."""
    from qpp.run.checks import local_folder

    assert local_folder(f"file://{tmp_path}/a%20b") == tmp_path / "a b"
    assert local_folder(str(tmp_path / "x")) == tmp_path / "x"
    assert local_folder("mlartifacts/table1") == Path("mlartifacts/table1")
    assert local_folder("mlflow-artifacts:/1") is None
    assert local_folder("s3://bucket/key") is None
    assert local_folder(None) is None
