"""MLflow -> pandas: every run of the store as one row, and lazy series and artifacts.

`load_runs` reads the store with an :class:`mlflow.MlflowClient` (no global MLflow state) into a frame with
the columns of ``mlflow.search_runs`` (``run_id``, ``experiment_id``, ``status``, ``start_time``,
``artifact_uri``, ``metrics.<key>`` as floats (only the *last* value of a series), ``params.<key>`` and
``tags.<key>`` as strings) plus ``mlflow_experiment`` (the experiment's name); `qpp.report.runs.normalize`
adds the columns the sections use. `Store` fetches full series (``get_metric_history``, or the run's episode
records artifact) and artifacts on demand.
"""

from __future__ import annotations

import tempfile
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from qpp.errors import QppError
from qpp.tracking import schema

__all__ = ["ReportError", "Store", "check_store", "load_runs"]


class ReportError(QppError, RuntimeError):
    """The report cannot be made (empty store, missing experiment, unwritable output): one line for the user."""


def _quiet() -> None:
    from qpp import tracking

    tracking.configure_environment()
    warnings.filterwarnings("ignore", module=r"sqlalchemy(\..*)?")
    warnings.filterwarnings("ignore", module=r"alembic(\..*)?")


def _client(uri: str):
    from qpp import tracking

    _quiet()
    return tracking.client(uri)


def check_store(uri: str) -> str:
    """The resolved URI; ReportError when it names no usable store (a missing SQLite file is not created)."""
    from qpp import tracking

    try:
        uri = tracking.resolve_uri(uri)
        db = tracking.sqlite_path(uri)
        if db is not None and not db.is_file():
            raise ReportError(f"no MLflow store at {db} (tracking.uri={uri}); train first, e.g. "
                              "python -m pipelines.train -m experiment=table1")
        if tracking.is_server(uri):
            tracking.check_server(uri)
    except tracking.TrackingError as e:
        raise ReportError(str(e)) from None
    return uri


def load_runs(uri: str) -> pd.DataFrame:
    """Every active run of every active experiment of the store at `uri`, one row each (see module doc).

    On a SQL store (SQLite, PostgreSQL) the runs, params, tags and latest metrics are read with one query
    per table (`qpp.tracking.read_runs`; MLflow's search_runs builds an object per value: ~40x slower on a
    5,000-run store); on a server through ``search_runs`` pages. Both give the same frame."""
    from mlflow.entities import ViewType
    from mlflow.exceptions import MlflowException
    from sqlalchemy.exc import SQLAlchemyError

    from qpp import tracking

    uri = check_store(uri)
    try:
        c = _client(uri)
        experiments = c.search_experiments(view_type=ViewType.ACTIVE_ONLY)
        frame = tracking.read_runs(c, {str(e.experiment_id): e.name for e in experiments})
        if frame is None:  # a server
            frame = pd.DataFrame(_search_rows(c, experiments))
    except MlflowException as e:
        raise ReportError(f"cannot read the MLflow store at {uri}: {e.message}") from None
    except SQLAlchemyError as e:
        raise ReportError(f"cannot read the MLflow store at {uri}: {tracking.store_message(e)}") from None
    if frame.empty:
        frame = pd.DataFrame(columns=["run_id", "experiment_id", "mlflow_experiment", "status", "start_time",
                                      "end_time", "artifact_uri"])
    return frame


def _search_rows(c: Any, experiments: list) -> list[dict[str, Any]]:
    """`_row` of every active run of `experiments`, through MLflow's search_runs pages."""
    from mlflow.entities import ViewType

    rows: list[dict[str, Any]] = []
    for exp in experiments:
        token = None
        while True:
            page = c.search_runs([exp.experiment_id], run_view_type=ViewType.ACTIVE_ONLY, max_results=5000,
                                 page_token=token)
            for run in page:
                rows.append(_row(run, exp.name))
            token = page.token
            if not token:
                break
    return rows


def _row(run: Any, experiment: str) -> dict[str, Any]:
    info, data = run.info, run.data
    row: dict[str, Any] = {
        "run_id": info.run_id, "experiment_id": info.experiment_id, "mlflow_experiment": experiment,
        "status": info.status, "start_time": pd.to_datetime(info.start_time, unit="ms", utc=True),
        "end_time": pd.to_datetime(info.end_time, unit="ms", utc=True) if info.end_time else pd.NaT,
        "artifact_uri": info.artifact_uri,
    }
    row.update({f"metrics.{k}": float(v) for k, v in data.metrics.items()})
    row.update({f"params.{k}": v for k, v in data.params.items()})
    row.update({f"tags.{k}": v for k, v in data.tags.items()})
    return row


class Store:
    """Series and artifacts of the runs of one tracking store, fetched on demand and cached."""

    def __init__(self, uri: str):
        self.uri = uri
        self.bulk = True  # read a SQL store's tables in bulk (qpp.tracking.read_*); False: per run, as on a server
        self._series: dict[tuple[str, str], pd.Series | None] = {}
        self._csv: dict[str, pd.DataFrame | None] = {}
        self._tmp = tempfile.TemporaryDirectory(prefix="qpp-report-artifacts-")

    def close(self) -> None:
        self._tmp.cleanup()

    @property
    def client(self):
        return _client(self.uri)

    def series(self, run_id: str, key: str, csv_name: str = schema.EPISODES_ARTIFACT) -> pd.Series | None:
        """The full series `key` (e.g. ``train/steps``) of a run, indexed by episode; None if not logged.

        From ``get_metric_history``; when the store has no history of it (an older schema), from the
        matching column of the run's `csv_name` artifact (``train/steps`` -> ``steps``).
        """
        cache = (run_id, key)
        if cache in self._series:
            return self._series[cache]
        out: pd.Series | None = None
        try:
            history = self.client.get_metric_history(run_id, key)
        except Exception:  # noqa: BLE001 - a missing series is reported as missing, never a crash
            history = []
        if history:
            steps = np.fromiter((m.step for m in history), dtype=np.int64, count=len(history))
            values = np.fromiter((m.value for m in history), dtype=float, count=len(history))
            out = pd.Series(values, index=steps, name=key).groupby(level=0).last().sort_index()
        else:
            out = self._from_records(run_id, key, csv_name)
        self._series[cache] = out
        return out

    def _from_records(self, run_id: str, key: str, csv_name: str = schema.EPISODES_ARTIFACT) -> pd.Series | None:
        """The column of series `key` in the run's episode records (``train/steps`` -> ``steps``), or None."""
        table = self.episodes_csv(run_id, csv_name)
        column = key.split("/", 1)[-1]
        if table is not None and column in table.columns and schema.EPISODE in table.columns:
            return pd.Series(pd.to_numeric(table[column], errors="coerce").to_numpy(float),
                             index=table[schema.EPISODE].astype(int).to_numpy(), name=key)
        return None

    def many(self, run_ids: Iterable[str], key: str) -> dict[str, pd.Series]:
        """`series` of several runs; runs without it are left out.

        On a SQL store the histories not yet cached are read in one query per 500 runs (`_histories`); runs
        without a history of `key` then fall back to their episode records, as in `series`."""
        run_ids = list(run_ids)
        todo = [r for r in dict.fromkeys(run_ids) if (r, key) not in self._series]
        histories = self._histories(todo, key) if todo else None
        if histories is not None:
            for run_id in todo:
                found = histories.get(run_id)
                self._series[(run_id, key)] = found if found is not None else self._from_records(run_id, key)
        found = {}
        for run_id in run_ids:
            s = self.series(run_id, key)
            if s is not None and len(s):
                found[run_id] = s
        return found

    def _histories(self, run_ids: list[str], key: str) -> dict[str, pd.Series] | None:
        """The metric histories of `key` of `run_ids` that a SQL store holds, as `series` builds them (the last
        value of each step, steps sorted); None on a server or when the store's tables cannot be read."""
        from qpp import tracking

        rows = tracking.read_histories(self.client, run_ids, key) if self.bulk else None
        if rows is None:
            return None
        if rows.empty:
            return {}
        rows = rows.sort_values(["run_uuid", "step", "timestamp"], kind="stable")
        rows = rows.drop_duplicates(["run_uuid", "step"], keep="last")
        out = {}
        for run_id, part in rows.groupby("run_uuid", sort=False):
            out[str(run_id)] = pd.Series(part["value"].to_numpy(float), index=part["step"].to_numpy(np.int64),
                                         name=key)
        return out

    def _local_artifacts(self, run_id: str) -> Path | None:
        """The run's artifact folder when it is a local one (a SQL store's ``file:`` artifact URIs), else None;
        the URIs of every run are read in one query the first time."""
        if not hasattr(self, "_roots"):
            from qpp import tracking

            self._roots: dict[str, str] = (tracking.read_artifact_uris(self.client) if self.bulk else None) or {}
        root = self._roots.get(run_id)
        if not root or not str(root).startswith("file://"):
            return None
        from urllib.parse import unquote, urlparse

        return Path(unquote(urlparse(str(root)).path))

    def artifact(self, run_id: str, path: str) -> Path | None:
        """A local copy of the run's artifact `path`, or None when it cannot be downloaded."""
        from qpp.report.md import slug

        local = self._local_artifacts(run_id)
        if local is not None and ".." not in Path(path).parts:
            return local / path if (local / path).is_file() else None
        dst = Path(self._tmp.name) / slug(run_id)
        target = dst / path
        if target.exists():
            return target
        dst.mkdir(parents=True, exist_ok=True)
        try:
            local = self.client.download_artifacts(run_id, path, str(dst))
        except Exception:  # noqa: BLE001 - missing or unreadable artifact: the caller falls back
            return None
        return Path(local) if Path(local).is_file() else None

    def episodes_csv(self, run_id: str, name: str = schema.EPISODES_ARTIFACT) -> pd.DataFrame | None:
        """The run's per-episode records: artifact `name`, else the same without ``.gz`` (an older run's)."""
        key = f"{run_id}/{name}"
        if key not in self._csv:
            path = self.artifact(run_id, name)
            if path is None and name.endswith(".gz"):
                path = self.artifact(run_id, name.removesuffix(".gz"))
            try:
                self._csv[key] = pd.read_csv(path) if path is not None else None
            except (OSError, ValueError):
                self._csv[key] = None
        return self._csv[key]

