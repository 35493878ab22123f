"""Reading a store in bulk: the SQL path of the report's loader gives exactly what MLflow's own
client gives, run by run and series by series."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from conftest import all_runs

from qpp import tracking
from qpp.report import load


@pytest.fixture(scope="module")
def small_store(tmp_path_factory):
    """Five runs in two experiments (one FAILED, one with a NaN latest metric and an extra series), an
    experiment without runs, and a deleted experiment with a run: what the bulk reader must leave out or keep."""
    from conftest import compose_config

    from qpp.run import run_job

    tmp = tmp_path_factory.mktemp("bulk")
    uri = f"sqlite:///{tmp}/mlflow.db"
    for overrides in (["algorithm=q", "seed=1"], ["algorithm=q_pathnum", "seed=2"],
                      ["algorithm=sspfq", "seed=3", "experiment=table2"], ["algorithm=q", "seed=4", "experiment=table2"]):
        cfg = compose_config([*overrides, "train.max_episodes=60", f"tracking.uri={uri}"])
        run_job(cfg, output_dir=tmp / "_".join(overrides), show_progress=False)
    c = tracking.client(uri)
    eid = tracking.ensure_experiment(uri, "odd")
    run = c.create_run(eid, tags={"qpp.preset": "q"})
    tracking.log_metrics(c, run.info.run_id, {"x": 1.0})
    c.log_metric(run.info.run_id, "nan_metric", float("nan"))
    tracking.log_series(c, run.info.run_id, {"steps": [5.0, 4.0, 4.0]}, [1, 2, 2], prefix="train/")
    c.set_terminated(run.info.run_id, "FAILED")
    tracking.ensure_experiment(uri, "empty")
    gone = tracking.ensure_experiment(uri, "gone")
    c.create_run(gone)
    c.delete_experiment(gone)
    return uri


def _canonical(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.sort_values("run_id").reset_index(drop=True)[sorted(frame.columns)]


def test_bulk_runs_frame_equals_mlflow_search_runs(small_store):
    """load_runs on a SQL store (one query per table) is MLflow's search_runs frame, value for value."""
    from mlflow.entities import ViewType

    c = tracking.client(small_store)
    bulk = load.load_runs(small_store)
    slow = pd.DataFrame(load._search_rows(c, c.search_experiments(view_type=ViewType.ACTIVE_ONLY)))
    assert len(bulk) == 5 and set(bulk["mlflow_experiment"]) == {"default", "table2", "odd"}
    pd.testing.assert_frame_equal(_canonical(bulk), _canonical(slow), check_dtype=False)
    assert bulk["metrics.nan_metric"].isna().sum() == 5  # NaN logged in one run, absent in the others


def test_bulk_series_equal_metric_histories_and_fall_back_to_the_records(small_store):
    """Store.many reads every run's series in one query: the same series as get_metric_history per run (last
    value of a repeated step), and a series without history comes from the episodes.csv.gz artifact."""
    frame = load.load_runs(small_store)
    ids = list(frame["run_id"])
    bulk, slow = load.Store(small_store), load.Store(small_store)
    slow.bulk = False  # as on a server: one get_metric_history per run
    try:
        for key in ("train/steps", "train/greedy_path_length", "train/share_set_length"):
            fast, ref = bulk.many(ids, key), slow.many(ids, key)
            assert fast.keys() == ref.keys(), key
            for run_id in ref:
                pd.testing.assert_series_equal(fast[run_id], ref[run_id], check_names=False)
        odd = frame.loc[frame["mlflow_experiment"] == "odd", "run_id"].item()
        assert bulk.many([odd], "train/steps")[odd].to_dict() == {1: 5.0, 2: 4.0}
        runs = {r.info.run_id: r for r in all_runs(small_store)}
        sspfq = next(i for i, r in runs.items() if r.data.tags.get("qpp.preset") == "sspfq")
        share = bulk.many([sspfq], "train/share_set_length")[sspfq]  # not a metric series: from the records
        records = bulk.episodes_csv(sspfq)
        assert np.array_equal(share.to_numpy(), records["share_set_length"].to_numpy(float))
        assert len(share) == runs[sspfq].data.metrics["n_episodes"]
    finally:
        bulk.close()
        slow.close()


def test_local_artifacts_are_read_in_place_and_equal_the_downloaded_ones(small_store):
    """A local artifact is read where it lies (no copy), with the same bytes as MLflow's download; a missing
    one is None."""
    frame = load.load_runs(small_store)
    run_id = frame.loc[frame["status"] == "FINISHED", "run_id"].iloc[0]
    fast, slow = load.Store(small_store), load.Store(small_store)
    slow.bulk = False
    try:
        for name in ("q_table.npy", "episodes.csv.gz", "config.yaml"):
            here, copied = fast.artifact(run_id, name), slow.artifact(run_id, name)
            assert here.read_bytes() == copied.read_bytes() and here != copied
            assert str(here).startswith(str(fast._local_artifacts(run_id)))
        assert fast.artifact(run_id, "missing.txt") is None
    finally:
        fast.close()
        slow.close()


def test_pg_server_binds_postgres_and_mlflow_to_localhost_and_keeps_the_password_off_the_command_line(
        tmp_path, monkeypatch):
    """`pg_server.start` runs initdb with TCP password auth, PostgreSQL with listen_addresses=127.0.0.1 and the
    MLflow server with --host 127.0.0.1 (by default); the backend URI with its password goes by environment,
    never on a command line; the password file is private (mode 600)."""
    import subprocess
    from types import SimpleNamespace

    from qpp.tracking import pg_server

    calls, spawned = [], []
    monkeypatch.setattr(pg_server, "pg_bin", lambda name: f"/pg/{name}")
    monkeypatch.setattr(pg_server, "_as_owner", lambda argv: argv)
    monkeypatch.setattr(pg_server, "_owner_ids", lambda: None)
    monkeypatch.setattr(pg_server, "_port_free", lambda port: True)

    def run(argv, what, timeout=0):
        calls.append(argv)
        if argv[0] == "/pg/initdb":
            (tmp_path / "srv" / "data" / "PG_VERSION").write_text("15\n")
        return ""

    class Cursor:
        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def execute(self, sql):
            calls.append([sql])

        def fetchone(self):
            return None

    monkeypatch.setattr(pg_server, "_run", run)
    monkeypatch.setattr(pg_server, "_connect", lambda port, password: SimpleNamespace(
        autocommit=False, cursor=Cursor, close=lambda: None))
    monkeypatch.setattr(subprocess, "run", lambda argv, **k: SimpleNamespace(returncode=3))  # pg_ctl status: down

    def popen(argv, env=None, **kwargs):
        spawned.append((argv, env))
        return SimpleNamespace(pid=12345, poll=lambda: None, returncode=None)

    monkeypatch.setattr(subprocess, "Popen", popen)
    monkeypatch.setattr(pg_server, "_healthy", lambda port, host="127.0.0.1": bool(spawned))
    uri = pg_server.start(tmp_path / "srv", port=5999, pg_port=5998)
    assert uri == "http://127.0.0.1:5999"
    initdb = next(c for c in calls if c[0] == "/pg/initdb")
    assert "--auth-host=scram-sha-256" in initdb and "-U" in initdb
    start = next(c for c in calls if c[0] == "/pg/pg_ctl" and "start" in c)
    assert "-c listen_addresses=127.0.0.1 -p 5998" in start[start.index("-o") + 1]
    assert ["CREATE DATABASE mlflow"] in calls
    (argv, env), = spawned
    assert argv[argv.index("--host") + 1] == "127.0.0.1" and argv[argv.index("--port") + 1] == "5999"
    password = (tmp_path / "srv" / "password").read_text().strip()
    assert len(password) >= 24 and (tmp_path / "srv" / "password").stat().st_mode & 0o777 == 0o600
    assert env["MLFLOW_BACKEND_STORE_URI"] == f"postgresql+psycopg2://qpp:{password}@127.0.0.1:5998/mlflow"
    assert not any(password in " ".join(map(str, c)) for c in [*calls, argv])
    assert not (tmp_path / "srv" / ".initdb-password").exists()
