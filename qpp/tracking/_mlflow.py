"""Every use of MLflow's internals, in one module, each beside the public API it stands in for.

qpp goes below MLflow's public API (``MlflowClient``, ``mlflow.entities``) only where that API is too slow or
has no equivalent. Nothing else in ``qpp/`` or ``pipelines/`` imports ``mlflow.store`` or runs SQL on MLflow's
tables (tests/test_mlflow_internals.py greps for it, and fails when MLflow moves what is relied on here):

=====================================================  ============================  ===============================
internal                                               what for                      fallback when it moved
=====================================================  ============================  ===============================
``MlflowClient._tracking_client.store``,               `sql_store`: the SQL store    None: callers use the client
``SqlAlchemyStore``                                    behind a client
``SqlAlchemyStore.ManagedSessionMaker``, ``_get_run``,  `insert_metrics`: one bulk    False: the caller logs through
``_check_run_is_active``,                              INSERT of a run's metrics     ``log_batch``
``_update_latest_metrics_if_necessary``, ``SqlMetric``
``SqlParam``, and the above                            `insert_params`: one bulk     False: ``log_batch``
                                                       INSERT of a new run's params
SQL on ``runs`` (``SqlAlchemyStore.engine``)           `run_status`                  ``get_run``
SQL on ``runs``, ``params``, ``tags``,                 `read_runs`,                  None: ``search_runs`` pages,
``latest_metrics``, ``metrics``                        `read_histories`,             ``get_metric_history``,
(``SqlAlchemyStore.engine``)                           `read_artifact_uris`          ``download_artifacts``
sqlite3 on ``experiments``, ``experiment_tags``        `checked_experiment` (no      None: ``ensure_experiment``
                                                       MLflow import, ~ms)
sqlite3 on ``alembic_version``, ``runs``               `sqlite_state`: a store's     none: needed before MLflow
                                                       revision and run count        opens (and breaks) a store
``mlflow/store/db_migrations/versions/*.py``,          `head_revision`               MLflow's own function
``mlflow.store.db.utils._get_latest_schema_revision``
``mlflow.store.db.utils.create_sqlalchemy_engine``,    `create_schema` in a given    ``MlflowClient(...)`` on the
``_initialize_tables``                                 file                          file (creates it too)
``SqlAlchemyStore._engine_map``                        `forget_engines`              nothing cached to forget
=====================================================  ============================  ===============================
"""

from __future__ import annotations

import functools
import importlib.util
import posixpath
import re
import sqlite3
import sys
from pathlib import Path
from typing import Any

QUIET_LOGGERS = ("alembic", "mlflow.store.db.utils", "mlflow.store.tracking.sqlalchemy_store")
"""MLflow's loggers that print a line per store start (schema checks, migrations): WARNING and up only."""

TABLES = {
    "runs": ("run_uuid", "experiment_id", "status", "start_time", "end_time", "artifact_uri", "lifecycle_stage"),
    "params": ("run_uuid", "key", "value"),
    "tags": ("run_uuid", "key", "value"),
    "latest_metrics": ("run_uuid", "key", "value", "is_nan"),
    "metrics": ("run_uuid", "key", "value", "is_nan", "step", "timestamp"),
    "experiments": ("experiment_id", "name", "artifact_location", "lifecycle_stage"),
    "experiment_tags": ("experiment_id", "key", "value"),
    "alembic_version": ("version_num",),
}
"""MLflow's tables and the columns of each that the SQL here reads."""

SQLITE_PREFIX = "sqlite:///"

METRIC_KEY = re.compile(r"^[\w\-. /:]{1,250}$")
"""Metric names MLflow accepts (alphanumerics, ``_ - . / :`` and spaces, at most 250 characters), when
they are also plain paths (:func:`plain_metric_key`)."""


# --------------------------------------------------------------------------------------------------
# The SQL store behind a client, and the bulk metric insert


def sql_store(client: Any) -> Any:
    """The SQLAlchemy store behind `client` (SQLite, or any database URI), or None (a server, or moved internals)."""
    try:
        from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

        store = client._tracking_client.store
    except (ImportError, AttributeError):  # an MLflow whose internals moved: the client's API still works
        return None
    return store if isinstance(store, SqlAlchemyStore) else None


def plain_metric_key(key: str) -> bool:
    """A name MLflow's own check (``mlflow.utils.validation``) would let through: allowed characters, and a path
    that normalises to itself (no ``//``, ``./``, leading ``/`` or ``..``)."""
    norm = posixpath.normpath(key)
    return bool(METRIC_KEY.match(key)) and norm == key and norm != "." and not norm.startswith(("..", "/"))


def _insert(client: Any, run_id: str, model: str, values: list[dict[str, Any]],
            then: Any = None) -> bool:
    """One transaction: the run must be active, then an executemany INSERT of `values` into the table of MLflow's
    ORM class `model` (``SqlMetric``, ``SqlParam``), then ``then(store, session, model class)``. False, having
    written nothing, on a server, for a row already stored or where MLflow's internals have moved; other store
    errors (full disk, locked) propagate as MlflowException."""
    store = sql_store(client)
    if store is None:
        return False
    try:
        import sqlalchemy
        from mlflow.exceptions import MlflowException
        from mlflow.store.tracking.dbmodels import models
    except ImportError:
        return False
    table = getattr(models, model, None)
    if table is None:
        return False
    try:
        with store.ManagedSessionMaker(read_only=False) as session:
            store._check_run_is_active(store._get_run(run_uuid=run_id, session=session))
            session.execute(sqlalchemy.insert(table), values)
            if then is not None:
                then(store, session, table)
    except MlflowException as e:
        if isinstance(e.__cause__, (sqlalchemy.exc.IntegrityError, AttributeError, TypeError)):
            return False  # rolled back by the session maker
        raise
    except (AttributeError, TypeError):
        return False
    return True


def insert_metrics(client: Any, run_id: str, rows: list[tuple[str, float, int, int]]) -> bool:
    """Insert finite (key, value, timestamp, step) rows in one transaction; False if this path cannot be taken.

    What ``log_batch`` does, without its per-value ORM objects (~70 us each, most of a run's logging cost on
    SQLite): the run must be active, then one executemany INSERT into ``metrics`` and MLflow's own
    ``_update_latest_metrics_if_necessary`` for the newest value of each key (``latest_metrics``, what
    ``search_runs`` returns). False, having written nothing, on a server, when a value is already stored (the
    same key, step, timestamp and value: log_batch skips those) or MLflow's store internals have moved; the
    caller then logs through log_batch (and a name MLflow refuses, :func:`plain_metric_key`, fails there with
    MLflow's own error). Other store errors (full disk, locked) propagate as MlflowException, as log_batch's
    would."""
    if not all(plain_metric_key(key) for key in {k for k, *_ in rows}):
        return False
    latest: dict[str, tuple[str, float, int, int]] = {}
    for row in rows:
        best = latest.get(row[0])
        if best is None or (row[3], row[2], row[1]) > (best[3], best[2], best[1]):
            latest[row[0]] = row

    def update_latest(store: Any, session: Any, metric: Any) -> None:
        store._update_latest_metrics_if_necessary(
            [metric(run_uuid=run_id, key=k, value=v, timestamp=t, step=s, is_nan=False)
             for k, v, t, s in latest.values()], session)

    values = [{"run_uuid": run_id, "key": k, "value": v, "timestamp": t, "step": s, "is_nan": False}
              for k, v, t, s in rows]
    return _insert(client, run_id, "SqlMetric", values, update_latest)


def insert_params(client: Any, run_id: str, params: dict[str, str]) -> bool:
    """Insert the params of a run that has none yet in one transaction; False if this path cannot be taken.

    What ``log_batch(params=...)`` does for a new run, without its per-param ORM merge (~12 ms a run of ~100
    params): the run must be active, then one executemany INSERT into ``params``. False, having written
    nothing, on a server, for a name MLflow would check (:func:`plain_metric_key`: MLflow's rule is the same),
    a param already stored, or moved internals; the caller then logs through log_batch."""
    if not all(plain_metric_key(key) for key in params):
        return False
    return _insert(client, run_id, "SqlParam", [{"run_uuid": run_id, "key": k, "value": v} for k, v in params.items()])


def run_status(client: Any, run_id: str) -> str:
    """The run's status (RUNNING, FINISHED, ...): one SELECT on ``runs`` in a SQL store, ``get_run`` elsewhere
    (which also loads every param, tag and metric of the run)."""
    store = sql_store(client)
    if store is not None:
        try:
            import sqlalchemy

            with store.engine.connect() as con:
                row = con.execute(sqlalchemy.text("SELECT status FROM runs WHERE run_uuid = :id"),
                                  {"id": run_id}).fetchone()
            if row is not None:
                return str(row[0])
        except (ImportError, AttributeError):
            pass
    return client.get_run(run_id).info.status


# --------------------------------------------------------------------------------------------------
# The report's bulk reads (a SQL store only; None elsewhere: the caller uses the client's API)


def read_runs(client: Any, experiments: dict[str, str]) -> Any:
    """The frame of ``mlflow.search_runs`` (``run_id``, ``experiment_id``, ``status``, ``start_time``,
    ``end_time``, ``artifact_uri``, ``metrics.<key>`` floats (latest values), ``params.<key>``, ``tags.<key>``)
    plus ``mlflow_experiment`` of every active run of `experiments` ({id: name}), read with one query for the
    runs and one per table of params, tags and latest metrics; None on a server.

    ``search_runs`` builds an object per value: ~40x slower on a 5,000-run store."""
    store = sql_store(client)
    if store is None:
        return None
    import numpy as np
    import pandas as pd
    import sqlalchemy

    active = "SELECT run_uuid FROM runs WHERE lifecycle_stage = 'active'"
    with store.engine.connect() as con:
        runs = pd.read_sql(sqlalchemy.text(
            "SELECT run_uuid, experiment_id, status, start_time, end_time, artifact_uri FROM runs "
            "WHERE lifecycle_stage = 'active'"), con)
        runs["experiment_id"] = runs["experiment_id"].astype(str)
        runs = runs[runs["experiment_id"].isin(experiments)].reset_index(drop=True)
        parts = []
        for table, prefix, extra in (("latest_metrics", "metrics.", ", is_nan"), ("params", "params.", ""),
                                     ("tags", "tags.", "")):
            values = pd.read_sql(sqlalchemy.text(
                f"SELECT run_uuid, key, value{extra} FROM {table} WHERE run_uuid IN ({active})"), con)
            values = values[values["run_uuid"].isin(runs["run_uuid"])]
            if extra:
                values["value"] = values["value"].astype(float).where(~values["is_nan"].astype(bool), np.nan)
            wide = values.pivot(index="run_uuid", columns="key", values="value")
            parts.append(wide.rename(columns=lambda k, p=prefix: p + k))
    frame = pd.DataFrame({
        "run_id": runs["run_uuid"], "experiment_id": runs["experiment_id"],
        "mlflow_experiment": runs["experiment_id"].map(experiments), "status": runs["status"],
        "start_time": pd.to_datetime(runs["start_time"], unit="ms", utc=True),
        "end_time": pd.to_datetime(runs["end_time"].where(runs["end_time"] > 0), unit="ms", utc=True),
        "artifact_uri": runs["artifact_uri"]})
    if frame.empty:
        return frame
    frame = frame.join(pd.concat(parts, axis=1), on="run_id")
    metrics = [c for c in frame.columns if c.startswith("metrics.")]
    frame[metrics] = frame[metrics].astype(float)
    return frame.reset_index(drop=True)


def read_histories(client: Any, run_ids: list[str], key: str) -> Any:
    """Every logged value of metric `key` of `run_ids`: a frame of ``run_uuid``, ``step``, ``timestamp``,
    ``value`` (NaN where logged as NaN), one query per 500 runs; None on a server or when the store's tables
    cannot be read."""
    store = sql_store(client)
    if store is None:
        return None
    import numpy as np
    import pandas as pd
    import sqlalchemy
    from sqlalchemy.exc import SQLAlchemyError

    query = sqlalchemy.text("SELECT run_uuid, step, timestamp, value, is_nan FROM metrics WHERE key = :key "
                            "AND run_uuid IN :ids").bindparams(sqlalchemy.bindparam("ids", expanding=True))
    frames = []
    try:
        with store.engine.connect() as con:
            for i in range(0, len(run_ids), 500):
                frames.append(pd.read_sql(query, con, params={"key": key, "ids": run_ids[i: i + 500]}))
    except SQLAlchemyError:
        return None
    rows = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
        columns=["run_uuid", "step", "timestamp", "value", "is_nan"])
    rows["value"] = rows["value"].astype(float).where(~rows["is_nan"].astype(bool), np.nan)
    return rows.drop(columns=["is_nan"])


def read_artifact_uris(client: Any) -> dict[str, str] | None:
    """{run id: artifact URI} of every run of the store, in one query; None on a server or on a read error."""
    store = sql_store(client)
    if store is None:
        return None
    import sqlalchemy
    from sqlalchemy.exc import SQLAlchemyError

    try:
        with store.engine.connect() as con:
            rows = con.execute(sqlalchemy.text("SELECT run_uuid, artifact_uri FROM runs")).all()
    except SQLAlchemyError:
        return None
    return {str(r[0]): r[1] for r in rows}


# --------------------------------------------------------------------------------------------------
# SQLite stores read with sqlite3, before (or without) MLflow


def checked_experiment(db: Path, name: str, tag: str, value: str) -> tuple[str, str] | None:
    """(id, artifact location) of the active experiment `name` of SQLite store `db` whose experiment tag `tag`
    is `value`, read read-only with sqlite3 (no MLflow import); None when there is none. sqlite3.Error
    propagates (a locked or foreign database)."""
    con = sqlite3.connect(f"{db.as_uri()}?mode=ro", uri=True, timeout=5)
    try:
        row = con.execute(
            "SELECT e.experiment_id, e.artifact_location FROM experiments e JOIN experiment_tags t "
            "ON t.experiment_id = e.experiment_id WHERE e.name = ? AND e.lifecycle_stage = 'active' "
            "AND t.key = ? AND t.value = ?", (name, tag, value)).fetchone()
    finally:
        con.close()
    return (str(row[0]), str(row[1])) if row else None


def sqlite_state(db: Path) -> dict:
    """What sqlite3 says of store `db`: ``ok`` and ``verdict`` (PRAGMA quick_check), ``tables``, ``revision``
    (alembic's, None without one) and ``runs`` (their number). sqlite3.DatabaseError propagates.

    Read-write: a process killed mid-transaction leaves a hot journal, which only a writer can roll back."""
    con = sqlite3.connect(str(db), timeout=30)
    try:
        verdict = [row[0] for row in con.execute("PRAGMA quick_check(5)").fetchall()]
        tables = {row[0] for row in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        revision = None
        if "alembic_version" in tables:
            row = con.execute("SELECT version_num FROM alembic_version").fetchone()
            revision = row[0] if row else None
        runs = con.execute("SELECT count(*) FROM runs").fetchone()[0] if "runs" in tables else 0
    finally:
        con.close()
    return {"ok": verdict == ["ok"], "verdict": "; ".join(verdict), "tables": tables, "revision": revision,
            "runs": runs}


# --------------------------------------------------------------------------------------------------
# Schema: its version, its creation, MLflow's engine cache


def migrations_folder() -> Path:
    """MLflow's alembic migration scripts (found without importing MLflow)."""
    spec = importlib.util.find_spec("mlflow")
    root = Path(next(iter(spec.submodule_search_locations or []), "")) if spec is not None else Path()
    return root / "store" / "db_migrations" / "versions"


@functools.lru_cache(maxsize=1)
def head_revision() -> str:
    """The alembic revision of the schema the installed MLflow creates and expects.

    Read from MLflow's migration scripts (``revision`` and ``down_revision`` of each) without importing MLflow
    (~1.6 s, which a sweep's launching process avoids); MLflow's own function when that fails."""
    revisions, parents = set(), set()
    for path in migrations_folder().glob("*.py"):
        text = path.read_text()
        rev = re.search(r"^revision\s*=\s*['\"](\w+)['\"]", text, re.M)
        if rev:
            revisions.add(rev.group(1))
            down = re.search(r"^down_revision\s*=\s*(.+)$", text, re.M)
            parents.update(re.findall(r"['\"](\w+)['\"]", down.group(1)) if down else ())
    heads = revisions - parents
    if len(heads) == 1:
        return heads.pop()
    from mlflow.store.db.utils import _get_latest_schema_revision

    return _get_latest_schema_revision()


def _schema_functions() -> tuple[Any, Any] | None:
    """MLflow's (create_sqlalchemy_engine, _initialize_tables), or None where they moved."""
    try:
        from mlflow.store.db.utils import _initialize_tables, create_sqlalchemy_engine
    except ImportError:
        return None
    return create_sqlalchemy_engine, _initialize_tables


def create_schema(path: Path) -> None:
    """MLflow's full schema in the new SQLite file `path` (no engine of it left cached)."""
    found = _schema_functions()
    if found is None:  # moved: MLflow's client creates the schema of a new file itself
        from mlflow import MlflowClient

        MlflowClient(tracking_uri=SQLITE_PREFIX + str(path)).search_experiments(max_results=1)
        forget_engines(path)
        return
    create_engine, initialize = found
    engine = create_engine(SQLITE_PREFIX + str(path))
    try:
        initialize(engine)
    finally:
        engine.dispose()


def forget_engines(db: Path) -> None:
    """Dispose of MLflow's cached SQLAlchemy engines on `db` (their pooled connections would go on reading and
    writing a replaced file)."""
    if "mlflow.store.tracking.sqlalchemy_store" not in sys.modules:
        return
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    engines = getattr(SqlAlchemyStore, "_engine_map", {})
    for uri in [u for u in list(engines) if _sqlite_file(u) == db]:
        engines.pop(uri).dispose()


def _sqlite_file(uri: str) -> Path | None:
    """The file of a ``sqlite:///`` URI (query dropped), else None."""
    return Path(uri[len(SQLITE_PREFIX):].split("?", 1)[0]) if uri.startswith(SQLITE_PREFIX) else None
