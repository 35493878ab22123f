"""Every use of MLflow's internals behind a client, in one module, each beside the public API it stands in for.

qpp goes below MLflow's public API (``MlflowClient``, ``mlflow.entities``) only where that API is too slow or
has no equivalent. Nothing else in ``qpp/`` or ``pipelines/`` imports ``mlflow.store`` or runs SQL on MLflow's
tables but this module and `qpp.tracking._mlflow_sqlite` (a store's schema and what sqlite3 reads of its file
before MLflow opens it); tests/test_mlflow_internals.py greps for it, and fails when MLflow moves what is relied
on here:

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
=====================================================  ============================  ===============================
"""

from __future__ import annotations

import posixpath
import re
from typing import Any

QUIET_LOGGERS = ("alembic", "mlflow.store.db.utils", "mlflow.store.tracking.sqlalchemy_store")
"""MLflow's loggers that print a line per store start (schema checks, migrations): WARNING and up only."""

TABLES = {
    "runs": ("run_uuid", "experiment_id", "status", "start_time", "end_time", "artifact_uri", "lifecycle_stage",
             "name"),
    "params": ("run_uuid", "key", "value"),
    "tags": ("run_uuid", "key", "value"),
    "latest_metrics": ("run_uuid", "key", "value", "is_nan"),
    "metrics": ("run_uuid", "key", "value", "is_nan", "step", "timestamp"),
    "experiments": ("experiment_id", "name", "artifact_location", "lifecycle_stage"),
    "experiment_tags": ("experiment_id", "key", "value"),
    "alembic_version": ("version_num",),
}
"""MLflow's tables and the columns of each that the SQL here and in `qpp.tracking._mlflow_sqlite` reads."""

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


CLIENT_MODULES = ("mlflow.tracking", "mlflow.store.tracking.sqlalchemy_store")
"""MLflow's modules a run's first client call imports (its client and its SQL store): a pool's worker imports them
as it starts (`qpp.run.warm_worker`), so its first job does not."""

