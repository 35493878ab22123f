"""hydra/launcher=joblib as qpp runs it: Hydra's joblib launcher on a pool of workers kept across sweeps.

Its `run_job` must leave what Hydra's leaves (files, logging, the task's config and Hydra config, the returned
value), and its pool must give each sweep's jobs that sweep's shared state and environment.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from conftest import CONF_DIR, run_pipeline, sweep_done


@pytest.fixture(scope="module")
def sweep_loader():
    """Hydra's config loader and a multirun's master config of qpp's config.yaml (Hydra's global state set)."""
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.utils import JobRuntime
    from hydra.types import RunMode

    from pipelines.cli import register_configs

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        loader = GlobalHydra.instance().config_loader()
        master = loader.load_configuration("config", overrides=["hydra/launcher=joblib"], run_mode=RunMode.MULTIRUN)
        JobRuntime.instance().set("name", "train")
        yield loader, master


def _job(loader, master, sweep_dir: Path):
    """Job 3 of a sweep into `sweep_dir`, composed as the launcher composes it (an env_set value included)."""
    from omegaconf import open_dict

    cfg = loader.load_sweep_config(master_config=master, sweep_overrides=[
        "algorithm=sspfq", "seed=3", f"hydra.sweep.dir={sweep_dir}", "+hydra.job.env_set.QPP_TEST_ENV=set"])
    with open_dict(cfg):
        cfg.hydra.job.id, cfg.hydra.job.num = "train_3", 3
    return cfg


def _observe(cfg):
    """A task function that records what a job sees: its config, flags, Hydra config, environment and folder."""
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    return {"cfg": OmegaConf.to_yaml(cfg), "struct": OmegaConf.is_struct(cfg), "readonly": OmegaConf.is_readonly(cfg),
            "type": str(OmegaConf.get_type(cfg)), "hydra": OmegaConf.to_yaml(HydraConfig.get()),
            "hydra_resolved": OmegaConf.to_yaml(HydraConfig.get().job_logging, resolve=True),
            "output_dir": HydraConfig.get().runtime.output_dir, "env": os.environ.get("QPP_TEST_ENV"),
            "cwd": os.getcwd()}


def _files(folder: Path, old: str, new: str) -> dict[str, str]:
    return {str(p.relative_to(folder)): p.read_text().replace(old, new) for p in sorted(folder.rglob("*"))
            if p.is_file()}


def test_qpps_run_job_leaves_what_hydras_run_job_leaves(sweep_loader, tmp_path):
    """The same job run by Hydra's run_job and by qpp's: equal .hydra/ files and job log, the task sees an equal
    config (flags and type too) and Hydra config, the environment and folder, and the returned values agree;
    afterwards the Hydra config is restored and the job's hydra node still resolves (its parent kept)."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.core.utils import run_job as hydras_run_job
    from hydra.types import HydraContext
    from omegaconf import OmegaConf

    from hydra_plugins.qpp_sweeper._hydra_private import callbacks
    from hydra_plugins.qpp_sweeper.launcher import run_job

    loader, master = sweep_loader
    before = HydraConfig.instance().cfg
    got = {}
    for name, runner in (("hydra", hydras_run_job), ("qpp", run_job)):
        cfg = _job(loader, master, tmp_path / name)
        context = HydraContext(config_loader=loader, callbacks=callbacks(cfg))
        ret = runner(hydra_context=context, task_function=_observe, config=cfg, job_dir_key="hydra.sweep.dir",
                     job_subdir_key="hydra.sweep.subdir")
        assert HydraConfig.instance().cfg is before
        got[name] = (ret, cfg)
    (theirs, their_cfg), (ours, our_cfg) = got["hydra"], got["qpp"]
    old, new = str(tmp_path / "hydra"), str(tmp_path / "qpp")
    assert _files(tmp_path / "hydra", old, new) == _files(tmp_path / "qpp", new, new)
    assert {k: v.replace(old, new) if isinstance(v, str) else v for k, v in theirs.return_value.items()} == (
        ours.return_value)
    assert ours.return_value["env"] == "set" and "QPP_TEST_ENV" not in os.environ
    assert (theirs.status, theirs.overrides, theirs.working_dir, theirs.task_name) == (
        ours.status, ours.overrides, ours.working_dir, ours.task_name)
    assert OmegaConf.to_yaml(theirs.cfg) == OmegaConf.to_yaml(ours.cfg)
    assert OmegaConf.to_yaml(theirs.hydra_cfg).replace(old, new) == OmegaConf.to_yaml(ours.hydra_cfg)
    assert OmegaConf.select(our_cfg, "hydra.job_logging.handlers.file.filename") == str(
        tmp_path / "qpp" / "3_sspfq_env1_s3" / "train.log")
    assert "hydra" in our_cfg and "hydra" not in ours.cfg


def test_hydra_launcher_joblib_is_qpps_launcher_with_joblibs_keys(sweep_loader):
    """``hydra/launcher=joblib`` composes to qpp's launcher, with every key of Hydra's joblib launcher config."""
    from hydra_plugins.hydra_joblib_launcher.config import JobLibLauncherConf

    _, master = sweep_loader
    launcher = master.hydra.launcher
    assert launcher._target_ == "hydra_plugins.qpp_sweeper.launcher.QppLauncher"
    assert set(launcher) == set(JobLibLauncherConf.__dataclass_fields__)


def _pid_and_state(value, tag):
    return os.getpid(), value, tag, os.environ.get("QPP_POOL_TEST")


_LOADS: list = []


def _count_load(value):
    _LOADS.append(value)
    os.environ["QPP_POOL_LOADS"] = str(len(_LOADS))


def _loads_seen(value, tag):
    return os.getpid(), os.environ.get("QPP_POOL_LOADS")


def test_a_pool_serves_the_next_sweep_with_the_same_workers_and_that_sweeps_state(monkeypatch):
    """Two sweeps on this process's pool: the same two worker processes serve both, each job gets its own sweep's
    shared value and the environment the launching process had for that sweep (a variable gone is gone)."""
    from qpp.sweep import pool

    try:
        monkeypatch.setenv("QPP_POOL_TEST", "first")
        first = pool.run(2, _pid_and_state, pool.pack("sweep 1"), [(i,) for i in range(8)], load=lambda v: None)
        monkeypatch.setenv("QPP_POOL_TEST", "second")
        second = pool.run(2, _pid_and_state, pool.pack("sweep 2"), [(i,) for i in range(8)], load=lambda v: None)
        monkeypatch.delenv("QPP_POOL_TEST")
        third = pool.run(2, _pid_and_state, pool.pack("sweep 3"), [(0,)], load=lambda v: None)
    finally:
        pool.shutdown()
    assert [r[1:] for r in first] == [("sweep 1", i, "first") for i in range(8)]
    assert [r[1:] for r in second] == [("sweep 2", i, "second") for i in range(8)]
    assert third[0][1:] == ("sweep 3", 0, None)
    workers = {r[0] for r in first + second + third}
    assert len(workers) <= 2 and os.getpid() not in workers


def test_a_sweeps_shared_state_is_loaded_once_a_worker(monkeypatch):
    """`run`'s shared value is unpickled and loaded once per worker and sweep, not once per job."""
    from qpp.sweep import pool

    try:
        seen = pool.run(2, _loads_seen, pool.pack("s"), [(i,) for i in range(12)], load=_count_load)
        again = pool.run(2, _loads_seen, pool.pack("t"), [(i,) for i in range(12)], load=_count_load)
    finally:
        pool.shutdown()
    per_worker: dict = {}
    for pid, loads in seen + again:
        per_worker.setdefault(pid, set()).add(loads)
    assert all(loads <= {"1", "2"} for loads in per_worker.values()), per_worker  # one load a sweep a worker


def test_a_pool_of_another_size_replaces_the_old_one():
    """A sweep with another number of workers gets a new pool; the old pool's workers are gone."""
    from qpp.sweep import pool

    try:
        two = {r[0] for r in pool.run(2, _pid_and_state, pool.pack(0), [(i,) for i in range(6)], load=lambda v: None)}
        assert pool.pool_size() == 2
        three = {r[0] for r in pool.run(3, _pid_and_state, pool.pack(0), [(i,) for i in range(9)],
                                        load=lambda v: None)}
        assert pool.pool_size() == 3
    finally:
        pool.shutdown()
    assert not two & three
    from qpp.tracking import lease

    assert not any(lease.pid_alive(p) for p in two)


def _fails(value, i):
    if i == 2:
        raise ValueError("job 2 failed")
    return i


def test_an_exception_in_a_job_is_raised_in_the_launching_process_and_ends_the_pool():
    """A job's exception reaches the caller (qpp's jobs never raise; Hydra's would), and the pool is ended."""
    from qpp.sweep import pool

    with pytest.raises(ValueError, match="job 2 failed"):
        pool.run(2, _fails, pool.pack(0), [(i,) for i in range(4)], load=lambda v: None)
    assert pool.pool_size() is None


def test_other_joblib_keys_hand_the_sweep_to_hydras_joblib_launch(tmp_path):
    """A joblib key other than n_jobs set away from its default: the sweep runs on Hydra's own joblib launch (its
    own log line), with the same outcome."""
    uri = f"sqlite:///{tmp_path}/s.db"
    common = ["-m", "experiment=table1", "seed=0", "train.max_episodes=30", f"tracking.uri={uri}",
              "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "-v"]
    ours = run_pipeline([*common, f"hydra.sweep.dir={tmp_path}/a"], cwd=tmp_path)
    theirs = run_pipeline([*common, "hydra.launcher.verbose=1", f"hydra.sweep.dir={tmp_path}/b",
                           "tracking.experiment=b"], cwd=tmp_path)
    assert ours.returncode == 0 and theirs.returncode == 0, (ours.stderr[-2000:], theirs.stderr[-2000:])
    assert "qpp's joblib launcher: 2 jobs on 2 workers" in ours.stderr + ours.stdout
    assert "Joblib.Parallel(" in theirs.stderr + theirs.stdout
    assert sweep_done(ours.stderr) == sweep_done(theirs.stderr) == {"jobs": 2, "run": 2, "skipped": 0, "failed": 0}
    shutil.rmtree(tmp_path / "mlartifacts", ignore_errors=True)


def test_a_study_runs_its_sweeps_in_one_process_on_one_pool_of_workers(tmp_path):
    """pipelines.reproduce with two experiments on 2 workers: every run of both sweeps is owned by one of the same
    two worker processes (one pool for the study), children of the reproducing process, and both sweeps finish."""
    import subprocess
    import sys

    from conftest import all_runs
    from qpp.tracking import lease

    uri = f"sqlite:///{tmp_path}/s.db"
    proc = subprocess.run([sys.executable, "-m", "pipelines.reproduce", "--experiments", "table1", "table2",
                           "--jobs", "2", "--no-report", "seed=range(0,3)", "train.max_episodes=20",
                           f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path}/sweeps/${{experiment.name}}"],
                          cwd=CONF_DIR.parent, capture_output=True, text=True, timeout=600,
                          env={**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", "QPP_PROGRESS": "0"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = all_runs(uri)
    by_experiment: dict[str, set[str]] = {}
    for r in runs:
        by_experiment.setdefault(r.data.tags["qpp.experiment"], set()).add(r.data.tags[lease.PID])
    assert set(by_experiment) == {"table1", "table2"} and len(runs) == 12
    assert len(set().union(*by_experiment.values())) <= 2, by_experiment


@pytest.mark.parametrize("code", [129, 130, 143])
def test_a_study_stops_at_a_sweep_stopped_by_a_signal(monkeypatch, code):
    """A sweep that exits as a signal stopped it (SIGHUP, Ctrl-C, SIGTERM) is the study's last stage: no later
    sweep starts, the report neither, and the study exits with that status."""
    from pipelines import reproduce

    calls: list[list[str]] = []
    monkeypatch.setattr(reproduce, "run", lambda cmd, **_: calls.append(cmd) or code)
    monkeypatch.setattr(reproduce, "report", lambda *a: pytest.fail("the report ran after a stopped sweep"))
    assert reproduce.main(["--experiments", "table1", "table2", "--jobs", "2", "tracking.uri=sqlite:////x/m.db"]) == (
        code)
    assert [c[4] for c in calls] == ["experiment=table1"]


@pytest.mark.slow
def test_sigterm_to_a_study_leaves_no_worker_and_starts_no_further_sweep(tmp_path):
    """A study (two experiments in one process, one pool) held mid-run in its first sweep: SIGTERM to its process
    group ends it with 143, every worker and loky's resource tracker exit, the held runs end KILLED and the second
    experiment never starts."""
    import signal
    import sqlite3
    import subprocess
    import sys

    from test_sweep_signals import HOOK, SAFETY, _group, _wait

    db = tmp_path / "s.db"
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", "QPP_TEST_BLOCK": f"{tmp_path}:0", "QPP_PROGRESS": "0",
           "PYTHONPATH": os.pathsep.join(filter(None, [str(HOOK), os.environ.get("PYTHONPATH")]))}
    for var in ("HYDRA_FULL_ERROR", "QPP_ARGV"):
        env.pop(var, None)
    proc = subprocess.Popen([sys.executable, "-m", "pipelines.reproduce", "--experiments", "table1", "table2",
                             "--jobs", "2", "--no-report", "seed=0", "train.max_episodes=30",
                             f"tracking.uri=sqlite:///{db}", f"hydra.sweep.dir={tmp_path}/sw/${{experiment.name}}"],
                            cwd=CONF_DIR.parent, env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        _wait(lambda: (tmp_path / "waiting-s0-r0").exists() or proc.poll() is not None, "saw a job held")
        assert proc.poll() is None, proc.stderr.read()[-3000:]
        members = _group(proc.pid) - {proc.pid}
        assert len(members) >= 3, members  # two workers and the resource tracker at least
        os.killpg(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=SAFETY)
        _wait(lambda: not (members & _group(proc.pid)), "saw every worker and the resource tracker exit", 60)
    finally:
        for pid in _group(proc.pid):
            os.kill(pid, signal.SIGKILL)
    assert proc.returncode == 143, err[-3000:]
    con = sqlite3.connect(db)
    rows = con.execute("SELECT r.status, t.value FROM runs r JOIN tags t ON t.run_uuid = r.run_uuid "
                       "WHERE t.key = 'qpp.experiment'").fetchall()
    con.close()
    assert rows and {experiment for _, experiment in rows} == {"table1"}, rows
    assert "RUNNING" not in {status for status, _ in rows} and "KILLED" in {status for status, _ in rows}, rows
