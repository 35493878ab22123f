"""What qpp relies on of MLflow's internals (qpp/tracking/_mlflow.py, _mlflow_sqlite.py) is still there, and nothing
else uses them.

Fails when an MLflow upgrade moves an import, an attribute or a table column that `qpp.tracking._mlflow` or
`qpp.tracking._mlflow_sqlite` uses, and when code outside those modules imports ``mlflow.store`` or runs SQL on
MLflow's tables.
"""

from __future__ import annotations

import re
import sqlite3
from pathlib import Path

import pytest

from qpp import tracking
from qpp.tracking import _mlflow, _mlflow_sqlite

ROOT = Path(__file__).resolve().parent.parent


def _tables(db: Path) -> dict[str, set[str]]:
    con = sqlite3.connect(db)
    try:
        names = [r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
        return {n: {r[1] for r in con.execute(f"PRAGMA table_info('{n}')")} for n in names}
    finally:
        con.close()


def test_the_imports_and_attributes_used_exist():
    """Every module, class, method and instance attribute `_mlflow` reaches for, on the installed MLflow."""
    import mlflow.store.db.utils as db_utils
    from mlflow.store.tracking.dbmodels.models import SqlMetric, SqlParam
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    for name in ("_get_run", "_check_run_is_active", "_update_latest_metrics_if_necessary", "_engine_map"):
        assert hasattr(SqlAlchemyStore, name), name
    for name in ("_initialize_tables", "create_sqlalchemy_engine", "_get_latest_schema_revision"):
        assert callable(getattr(db_utils, name)), name
    assert _mlflow_sqlite._schema_functions() == (db_utils.create_sqlalchemy_engine, db_utils._initialize_tables)
    assert SqlMetric.__tablename__ == "metrics"
    assert {"run_uuid", "key", "value", "timestamp", "step", "is_nan"} <= {c.name for c in SqlMetric.__table__.columns}
    assert SqlParam.__tablename__ == "params"
    assert {"run_uuid", "key", "value"} <= {c.name for c in SqlParam.__table__.columns}


def test_a_sqlite_client_has_the_sql_store_with_a_session_maker(tmp_store):
    """The client's store is found (`sql_store`), and it has the session maker and engine the bulk paths use;
    a server's client has none."""
    store = _mlflow.sql_store(tracking.client(tmp_store))
    assert store is not None and callable(store.ManagedSessionMaker) and store.engine is not None
    assert _mlflow.sql_store(tracking.client("http://127.0.0.1:9")) is None


def test_the_tables_and_columns_queried_exist_in_a_fresh_store(tmp_path):
    """Every table and column `_mlflow`'s SQL reads (`TABLES`) is in a store the installed MLflow creates."""
    db = tmp_path / "fresh.db"
    _mlflow_sqlite.create_schema(db)
    found = _tables(db)
    for table, columns in _mlflow.TABLES.items():
        assert table in found, table
        assert set(columns) <= found[table], (table, set(columns) - found[table])


def test_the_schema_revision_read_from_the_scripts_is_mlflows_own(tmp_path):
    """The migration scripts' head (read without importing MLflow) is MLflow's latest revision and the one a new
    store records."""
    from mlflow.store.db.utils import _get_latest_schema_revision

    assert _mlflow_sqlite.migrations_folder().is_dir()
    assert _mlflow_sqlite.head_revision() == _get_latest_schema_revision()
    db = tmp_path / "fresh.db"
    _mlflow_sqlite.create_schema(db)
    assert _mlflow_sqlite.inspect(db).revision == _mlflow_sqlite.head_revision()


def test_without_the_schema_internals_a_store_is_created_through_the_client(tmp_path, monkeypatch):
    """The fallback of `create_schema` (MLflow's client) makes the same tables, and leaves no engine cached."""
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    monkeypatch.setattr(_mlflow_sqlite, "_schema_functions", lambda: None)
    db = tmp_path / "client.db"
    _mlflow_sqlite.create_schema(db)
    reference = tmp_path / "internal.db"
    monkeypatch.undo()
    _mlflow_sqlite.create_schema(reference)
    assert _tables(db) == _tables(reference)
    assert not [u for u in SqlAlchemyStore._engine_map if str(db) in u]


def test_on_a_server_the_bulk_paths_step_aside(tmp_store, monkeypatch):
    """Without a SQL store (a server, or moved internals) the bulk reads say None and the insert says False, so
    that their callers use the client's public API."""
    c = tracking.client(tmp_store)
    eid = tracking.ensure_experiment(tmp_store, "aside")
    run_id = c.create_run(eid).info.run_id
    monkeypatch.setattr(_mlflow, "sql_store", lambda client: None)
    assert _mlflow.read_runs(c, {eid: "aside"}) is None
    assert _mlflow.read_histories(c, [run_id], "x") is None
    assert _mlflow.read_artifact_uris(c) is None
    assert _mlflow.insert_metrics(c, run_id, [("x", 1.0, 0, 0)]) is False
    assert c.get_metric_history(run_id, "x") == []
    assert _mlflow.insert_params(c, run_id, {"p": "1"}) is False and c.get_run(run_id).data.params == {}
    assert _mlflow.run_status(c, run_id) == "RUNNING"  # through get_run
    c.set_terminated(run_id, "KILLED")
    assert _mlflow.run_status(c, run_id) == "KILLED"


def test_bulk_params_and_status_equal_what_the_client_logs_and_reads(tmp_store):
    """`insert_params` stores what log_batch stores (a run's params as get_run reads them back); a run that has a
    param already, or a name MLflow would refuse, is left to log_batch (False, nothing written); an ended run is
    refused as log_batch refuses it. `run_status` reads what get_run reads."""
    from mlflow.entities import Param
    from mlflow.exceptions import MlflowException

    c = tracking.client(tmp_store)
    eid = tracking.ensure_experiment(tmp_store, "params")
    bulk, batch = (c.create_run(eid).info.run_id for _ in range(2))
    params = {"algorithm.alpha": "0.5", "map.name": "env1", "seed": "3", "x": "a" * 6000}
    assert _mlflow.insert_params(c, bulk, params) is True
    c.log_batch(batch, params=[Param(k, v) for k, v in params.items()])
    assert c.get_run(bulk).data.params == c.get_run(batch).data.params == params
    assert _mlflow.insert_params(c, bulk, {"seed": "3", "new": "1"}) is False
    assert c.get_run(bulk).data.params == params
    assert _mlflow.insert_params(c, bulk, {"bad//key": "1"}) is False
    for run_id in (bulk, batch):
        assert _mlflow.run_status(c, run_id) == c.get_run(run_id).info.status == "RUNNING"
    c.set_terminated(bulk, "FINISHED")
    assert _mlflow.run_status(c, bulk) == "FINISHED"
    c.delete_run(batch)
    for log in (lambda: _mlflow.insert_params(c, batch, {"late": "1"}),
                lambda: c.log_batch(batch, params=[Param("late", "1")])):
        with pytest.raises(MlflowException, match="must be in the 'active' state"):
            log()


def _sources() -> list[Path]:
    return sorted(p for d in ("qpp", "pipelines") for p in (ROOT / d).rglob("*.py"))


def test_no_module_but_mlflow_internals_touches_them(tmp_path):
    """Outside qpp/tracking/_mlflow.py and _mlflow_sqlite.py no module of qpp/ or pipelines/ imports mlflow.store,
    reaches into a client's store or runs SQL on a table of MLflow's (every table a fresh store has)."""
    db = tmp_path / "fresh.db"
    _mlflow_sqlite.create_schema(db)
    tables = "|".join(sorted(map(re.escape, _tables(db)), key=len, reverse=True))
    forbidden = re.compile(rf"mlflow\.store|_tracking_client|SqlAlchemyStore|sqlite_master|"
                           rf"\b(?:FROM|JOIN|INTO|UPDATE|TABLE)\s+(?:{tables})\b|\{{table\}}")
    own = {ROOT / "qpp" / "tracking" / "_mlflow.py", ROOT / "qpp" / "tracking" / "_mlflow_sqlite.py"}
    assert all(forbidden.search(p.read_text()) for p in own)  # the pattern finds what the modules hold
    found = [f"{p.relative_to(ROOT)}:{i}: {line.strip()}" for p in _sources() if p not in own
             for i, line in enumerate(p.read_text().splitlines(), 1) if forbidden.search(line)]
    assert not found, "\n".join(found)


@pytest.mark.parametrize("module", ["qpp.tracking", "qpp.tracking.ui", "qpp.tracking.pg_server", "qpp.report"])
def test_importing_sets_no_environment_and_imports_no_mlflow(module):
    """No import-time side effect: importing the tracking package (or the report) sets no environment variable
    and imports neither MLflow nor SQLAlchemy."""
    import subprocess
    import sys

    code = (f"import os, sys; before = dict(os.environ); import {module}; "
            "print(sorted(k for k in os.environ if os.environ[k] != before.get(k))); "
            "print(sorted(m for m in ('mlflow', 'sqlalchemy', 'alembic') if m in sys.modules))")
    env = {k: v for k, v in __import__("os").environ.items() if not k.startswith(("MLFLOW_", "QPP_"))}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env, cwd=ROOT)
    assert proc.stdout.splitlines() == ["[]", "[]"]
