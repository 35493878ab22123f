"""A file a user points tracking.uri at: never deleted or changed unless it is a store qpp created; another
program's database, a store of another MLflow schema, a half-migrated or damaged store refused in one line before
any job; an empty file becomes a store; two names of one store are one store.

Each file is fingerprinted (bytes, inode, modification time, the files beside it) before and after.
"""

from __future__ import annotations

import hashlib
import os
import sqlite3
import subprocess
from pathlib import Path

import pytest

from conftest import run_pipeline
from test_integrity import _sql as sql, _store_with_runs
from qpp import tracking
from qpp.tracking import _mlflow_sqlite, locks, store

TINY = ["-m", "experiment=table2", "seed=0", "train.max_episodes=20"]
"""A two-job sweep (q, sspfq on env1), 20 episodes at most."""


def fingerprint(path: Path) -> tuple:
    """What must not change: the file's bytes, inode and modification time, and the names in its folder."""
    st = path.stat()
    return (hashlib.sha256(path.read_bytes()).hexdigest(), st.st_ino, st.st_mtime_ns,
            sorted(p.name for p in path.parent.iterdir()))


def notes_db(folder: Path) -> Path:
    """Another program's SQLite database: a ``notes`` table with two rows."""
    folder.mkdir(parents=True, exist_ok=True)
    db = folder / "notes.db"
    con = sqlite3.connect(db)
    con.execute("CREATE TABLE notes (id INTEGER PRIMARY KEY, text TEXT)")
    con.executemany("INSERT INTO notes (text) VALUES (?)", [("buy milk",), ("call bob",)])
    con.commit()
    con.close()
    return db


def mlflow_store(folder: Path, runs: int = 0) -> Path:
    """An MLflow store with experiment ``table2`` and `runs` FINISHED runs (`folder`/st/mlflow.db)."""
    return _store_with_runs(folder, runs)[1]


def refused(db: Path) -> str:
    """`tracking.check_store` on `db` raises a one-line TrackingError: its text."""
    tracking.forget()
    with pytest.raises(tracking.TrackingError) as info:
        tracking.check_store(f"sqlite:///{db}")
    assert "\n" not in str(info.value)
    return str(info.value)


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr + proc.stdout
    return errors[0]


# --------------------------------------------------------------------------------------------------
# Another program's file


def test_a_sweep_into_another_programs_sqlite_file_is_refused_and_leaves_it_unchanged(tmp_path):
    """tracking.uri=sqlite:///notes.db (a ``notes`` table): exit 2, one line naming the table, no job, the file
    and its folder exactly as they were."""
    db = notes_db(tmp_path / "data")
    before = fingerprint(db)
    proc = run_pipeline([*TINY, f"tracking.uri=sqlite:///{db}", f"hydra.sweep.dir={tmp_path / 'sw'}"], cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-3000:]
    line = one_error_line(proc)
    assert "not an MLflow store" in line and "tables notes" in line and str(db) in line
    assert fingerprint(db) == before
    assert not (tmp_path / "sw" / ".qpp_jobs").exists() or not list((tmp_path / "sw" / ".qpp_jobs").iterdir())


def test_a_client_on_another_programs_file_never_adds_mlflow_tables(tmp_path):
    """MLflow's client would add its schema to any SQLite file: `tracking.client` refuses first."""
    db = notes_db(tmp_path)
    before = fingerprint(db)
    tracking.forget()
    with pytest.raises(tracking.TrackingError, match="not an MLflow store"):
        tracking.client(f"sqlite:///{db}")
    assert fingerprint(db) == before


def test_the_report_on_another_programs_file_is_one_line_and_leaves_it_unchanged(tmp_path):
    """python -m pipelines.report tracking.uri=sqlite:///notes.db: exit 2, one line, the file unchanged."""
    import sys

    db = notes_db(tmp_path / "data")
    before = fingerprint(db)
    proc = subprocess.run([sys.executable, "-m", "pipelines.report", f"tracking.uri=sqlite:///{db}",
                           f"report.out={tmp_path / 'rep'}"], cwd=tmp_path, capture_output=True, text=True,
                          env={**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}, timeout=600)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert "not an MLflow store" in one_error_line(proc)
    assert fingerprint(db) == before


def test_a_file_that_is_not_sqlite_is_refused_and_left_unchanged(tmp_path):
    db = tmp_path / "notes.db"
    db.write_text("my notes, not a database\n" * 100)
    before = fingerprint(db)
    assert "is not an SQLite database" in refused(db)
    assert fingerprint(db) == before


def test_a_database_of_indexes_or_with_another_programs_mark_is_not_taken_for_an_empty_one(tmp_path):
    """No table but a mark of another program (``PRAGMA user_version``): refused, unchanged."""
    db = tmp_path / "app.db"
    sql(db, "PRAGMA user_version = 7")
    before = fingerprint(db)
    assert "not an MLflow store" in refused(db)
    assert fingerprint(db) == before


# --------------------------------------------------------------------------------------------------
# MLflow stores qpp did not create, or cannot use


def test_a_store_of_another_schema_revision_with_experiments_but_no_runs_is_refused_unchanged(tmp_path):
    db = mlflow_store(tmp_path)
    sql(db, "UPDATE alembic_version SET version_num = '0123456789ab'")
    before = fingerprint(db)
    line = refused(db)
    assert "schema revision 0123456789ab" in line and "2 experiments, 0 runs" in line and store.head_revision() in line
    assert fingerprint(db) == before


@pytest.mark.parametrize("damage", ["tmp_table", "no_revision"])
def test_a_half_created_store_without_qpps_marker_is_refused_and_left_unchanged(tmp_path, damage):
    """MLflow's own in-place creation killed half-way (leftover ``_alembic_tmp_*`` tables, or no revision) and no
    run: qpp cannot prove it made the file, so it is refused with how to recover, not rebuilt."""
    db = mlflow_store(tmp_path)
    sql(db, "CREATE TABLE _alembic_tmp_experiments (x INTEGER)" if damage == "tmp_table"
        else "DELETE FROM alembic_version")
    before = fingerprint(db)
    line = refused(db)
    assert "half-created or half-migrated" in line and "0 runs" in line and "mlflow db upgrade" in line
    assert fingerprint(db) == before


def test_a_store_qpp_began_and_never_finished_is_rebuilt(tmp_path):
    """A file holding qpp's creation marker (and a half schema, no runs) is qpp's own: rebuilt, and usable."""
    db = mlflow_store(tmp_path)
    sql(db, f"CREATE TABLE {_mlflow_sqlite.MARKER_TABLE} (pid INTEGER)", "CREATE TABLE _alembic_tmp_runs (x INTEGER)",
        "DELETE FROM alembic_version")
    tracking.forget()
    tracking.check_store(f"sqlite:///{db}")
    state = _mlflow_sqlite.inspect(db)
    assert state.revision == store.head_revision() and not state.marker and "_alembic_tmp_runs" not in state.tables
    assert tracking.ensure_experiment(f"sqlite:///{db}", "after")


def test_a_store_lacking_an_mlflow_table_is_refused_before_any_job(tmp_path):
    """A dropped ``latest_metrics`` table: one line naming it, exit 2, before the first job; unchanged."""
    db = mlflow_store(tmp_path, runs=1)
    sql(db, "DROP TABLE latest_metrics")
    before = fingerprint(db)
    proc = run_pipeline([*TINY, f"tracking.uri=sqlite:///{db}", f"hydra.sweep.dir={tmp_path / 'sw'}"], cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-3000:]
    line = one_error_line(proc)
    assert "damaged MLflow store" in line and "latest_metrics" in line
    assert fingerprint(db) == before


def test_a_store_lacking_a_column_names_the_column(tmp_path):
    db = mlflow_store(tmp_path)
    sql(db, "ALTER TABLE experiment_tags DROP COLUMN value")
    assert "experiment_tags.value" in refused(db)


def test_the_expected_tables_are_those_of_a_store_the_installed_mlflow_creates(tmp_path, monkeypatch):
    """`expected_tables` without its cache (a schema made in a temporary folder) equals a fresh store's tables."""
    monkeypatch.setenv(_mlflow_sqlite.CACHE_VAR, str(tmp_path / "cache"))
    _mlflow_sqlite.expected_tables.cache_clear()
    try:
        found = _mlflow_sqlite.expected_tables()
        assert (tmp_path / "cache").is_dir()
        db = tmp_path / "fresh.db"
        _mlflow_sqlite.create_schema(db)
        assert found == _mlflow_sqlite.inspect(db).tables
        assert {"runs", "latest_metrics", "alembic_version"} <= set(found)
    finally:
        _mlflow_sqlite.expected_tables.cache_clear()


# --------------------------------------------------------------------------------------------------
# Empty files, leftovers, names


def test_an_empty_file_becomes_a_new_store(tmp_path):
    """A 0-byte file (``touch mlflow.db``) holds nothing: it becomes a store, as SQLite and MLflow would make it."""
    db = tmp_path / "mlflow.db"
    db.touch()
    tracking.forget()
    assert tracking.ensure_experiment(f"sqlite:///{db}", "x")
    assert _mlflow_sqlite.inspect(db).revision == store.head_revision()


def test_a_new_store_through_a_symlink_is_made_beside_its_target_and_the_link_stays(tmp_path):
    (tmp_path / "real").mkdir()
    target = tmp_path / "real" / "s.db"
    target.touch()
    link = tmp_path / "link.db"
    link.symlink_to(target)
    tracking.forget()
    tracking.check_store(f"sqlite:///{link}")
    assert link.is_symlink() and _mlflow_sqlite.inspect(target).revision == store.head_revision()


def test_only_qpps_own_leftovers_of_a_killed_creation_are_removed(tmp_path):
    """Beside a store being created: a temporary store of qpp's (its name, its marker) and its journal go; a file
    of the same prefix that qpp did not write stays."""
    db = tmp_path / "mlflow.db"
    own = tmp_path / f".mlflow.db{store.TMP_MARK}123-abcdef01"
    _mlflow_sqlite.mark(own)
    Path(f"{own}-journal").write_bytes(b"x")
    other = tmp_path / f".mlflow.db{store.TMP_MARK}mine"
    other.write_text("keep me")
    unmarked = tmp_path / f".mlflow.db{store.TMP_MARK}999-abcdef02"
    sql(unmarked, "CREATE TABLE notes (x)")
    with locks.creation_lock(db):
        store.create(db)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["mlflow.db", "mlflow.db-lock", other.name, unmarked.name])


def test_two_names_of_one_store_resolve_to_one_file_and_share_its_locks(tmp_path):
    """A symlink and its target: the same resolved URI, creation lock and run-key lock file."""
    from qpp.tracking import lease

    db = tmp_path / "s.db"
    db.touch()
    link = tmp_path / "link.db"
    link.symlink_to(db)
    assert tracking.resolve_uri(f"sqlite:///{link}") == tracking.resolve_uri(f"sqlite:///{db}") == f"sqlite:///{db}"
    assert tracking.resolve_uri(str(link)) == f"sqlite:///{db}"
    assert lease.lock_path(link, "k" * 64) == lease.lock_path(db, "k" * 64) == Path(f"{db}-leases") / f"{'k' * 64}.lock"
    assert locks.file_identity(link) == locks.file_identity(db) is not None


def test_a_store_with_two_hard_links_is_refused(tmp_path):
    """Two hard links: SQLite's journal would be kept beside each name; refused in one line, unchanged."""
    db = mlflow_store(tmp_path)
    os.link(db, tmp_path / "other.db")
    before = fingerprint(db)
    assert "2 hard links" in refused(db)
    assert fingerprint(db) == before


@pytest.mark.slow
def test_two_identical_sweeps_through_a_store_and_a_symlink_to_it_run_each_job_once(tmp_path):
    """The same sweep twice at once, through s.db and through link.db -> s.db: one FINISHED run per run key, none
    KILLED (each waited for the key the other held, instead of taking its live run for a stale one)."""
    import sys

    db = tmp_path / "s.db"
    tracking.ensure_experiment(f"sqlite:///{db}", "table1")
    link = tmp_path / "link.db"
    link.symlink_to(db)
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}
    for var in ("HYDRA_FULL_ERROR", "QPP_PROGRESS", "QPP_ARGV"):
        env.pop(var, None)
    args = ["-m", "experiment=table1", "algorithm=q", "seed=0,1,2,3", "map=maze-32-32-2",
            "algorithm.epsilon.schedule=constant", "algorithm.epsilon.initial=1.0", "train.max_steps=50000",
            "convergence.stop=false", "train.max_episodes=600"]
    procs = [subprocess.Popen([sys.executable, "-m", "pipelines.train", *args, f"tracking.uri=sqlite:///{name}",
                               f"hydra.sweep.dir={tmp_path / name.stem}"], cwd=tmp_path, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for name in (db, link)]
    errs = [p.communicate(timeout=1800)[1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], errs
    con = sqlite3.connect(db)
    rows = con.execute("SELECT r.status, t.value FROM runs r JOIN tags t ON t.run_uuid = r.run_uuid "
                       "AND t.key = 'qpp.run_key'").fetchall()
    con.close()
    assert sorted(status for status, _ in rows) == ["FINISHED"] * 4, rows
    assert len({key for _, key in rows}) == 4
