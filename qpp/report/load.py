"""MLflow -> pandas: every run of the store as one row, normalised for the report, and lazy series/artifacts.

`load_runs` reads the store with an :class:`mlflow.MlflowClient` (no global MLflow state) into a frame with
the columns of ``mlflow.search_runs`` (``run_id``, ``experiment_id``, ``status``, ``start_time``,
``artifact_uri``, ``metrics.<key>`` as floats (only the *last* value of a series), ``params.<key>`` and
``tags.<key>`` as strings) plus ``mlflow_experiment`` (the experiment's name). `normalize` adds the
columns the sections use (``experiment``, ``preset``, ``map``, ``seed``, ``episodes``, ``outcome``,
``censor_at``, ``used``); `Store` fetches full series (``get_metric_history``, or the ``episodes.csv``
artifact) and artifacts on demand.

Which runs are used: FINISHED runs only; FAILED, KILLED and RUNNING runs (and deleted runs, which MLflow
hides) are excluded and counted; a FINISHED run tagged ``qpp.superseded_by`` (an older run after a
``rerun=true``), or one of the same experiment, preset, map, scenario, variant and seed as a newer FINISHED
run, is excluded and counted as superseded. A run's variant (column ``variant``) is read from its params
(`qpp.report.variants.variant_ids`): runs of another config never supersede each other, and
`qpp.report.variants.select` then keeps one variant per experiment, preset and map.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from qpp.report.variants import variant_ids  # noqa: E402

__all__ = ["OUTCOMES", "STATUSES", "ReportError", "Store", "check_store", "load_runs", "metric", "normalize", "param"]

STATUSES = ("FINISHED", "FAILED", "KILLED", "RUNNING", "SCHEDULED")
"""MLflow run statuses, in the order the header counts them."""

OUTCOMES = ("converged", "censored", "unknown")
"""A FINISHED run's convergence outcome; 'unknown' when its convergence metrics are missing."""

IDENTITY_PARAMS = ("map.scen_index", "map.scen_sample", "map.moves", "map.random.size", "map.random.density", "map.random.seed",
                   "map.perturb.seed", "map.perturb.cells", "map.kind", "map.size", "map.seed", "map.pair",
                   "map.diagonal_cost")
"""Params that tell apart runs of one experiment, preset, map name and seed (besides those)."""


class ReportError(RuntimeError):
    """The report cannot be made (empty store, missing experiment, unwritable output): one line for the user."""

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))


def _quiet() -> None:
    from qpp import tracking

    tracking.configure_environment()
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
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
    """Every active run of every active experiment of the store at `uri`, one row each (see module doc)."""
    from mlflow.entities import ViewType
    from mlflow.exceptions import MlflowException

    uri = check_store(uri)
    try:
        c = _client(uri)
        experiments = c.search_experiments(view_type=ViewType.ACTIVE_ONLY)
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
    except MlflowException as e:
        raise ReportError(f"cannot read the MLflow store at {uri}: {e.message}") from None
    frame = pd.DataFrame(rows)
    if frame.empty:
        frame = pd.DataFrame(columns=["run_id", "experiment_id", "mlflow_experiment", "status", "start_time",
                                      "end_time", "artifact_uri"])
    return frame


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


def metric(frame: pd.DataFrame, name: str) -> pd.Series:
    """``metrics.<name>`` as floats, all NaN when the column is missing (an older schema)."""
    col = f"metrics.{name}"
    if col not in frame.columns:
        return pd.Series(np.nan, index=frame.index, dtype=float)
    return pd.to_numeric(frame[col], errors="coerce").astype(float)


def param(frame: pd.DataFrame, name: str) -> pd.Series:
    """``params.<name>`` as strings (None where missing; ``null`` params read as None)."""
    col = f"params.{name}"
    if col not in frame.columns:
        return pd.Series(None, index=frame.index, dtype=object)
    return frame[col].where(frame[col].notna() & (frame[col].astype(str) != "null"), None)


def _tag(frame: pd.DataFrame, name: str) -> pd.Series:
    col = f"tags.{name}"
    if col not in frame.columns:
        return pd.Series(None, index=frame.index, dtype=object)
    return frame[col].where(frame[col].notna() & (frame[col].astype(str) != ""), None)


def _first(*series: pd.Series, default: str) -> pd.Series:
    out = series[0].copy()
    for s in series[1:]:
        out = out.where(out.notna(), s)
    return out.fillna(default).astype(str)


def normalize(frame: pd.DataFrame) -> pd.DataFrame:
    """`frame` (``load_runs`` or ``mlflow.search_runs`` columns) with the report's columns added.

    * ``experiment``: the MLflow experiment's name (column ``mlflow_experiment`` or ``experiment_name``; runs
      written elsewhere with ``tracking.experiment=...`` belong there), else tag qpp.experiment, else the
      experiment id;
    * ``preset`` (tag qpp.preset, else param algorithm.name), ``map`` (tag qpp.map, else param map.name),
      ``seed`` (tag qpp.seed, else param seed; nullable integer); ``variant`` (the id of its config but the
      seed, from its params; '' without params);
    * ``episodes``: episodes_to_convergence of converged runs (NaN otherwise); ``outcome``: one of OUTCOMES;
      ``censor_at``: metric n_episodes (else param train.max_episodes) of censored runs: where they stopped;
    * ``used``: FINISHED and not superseded; ``excluded``: why not ('' when used).
    """
    df = frame.copy()
    for col in ("run_id", "status", "experiment_id"):
        if col not in df.columns:
            df[col] = None
    if "start_time" not in df.columns:
        df["start_time"] = pd.NaT
    named = "mlflow_experiment" in df.columns or "experiment_name" in df.columns
    name = df["mlflow_experiment"] if "mlflow_experiment" in df.columns else (
        df["experiment_name"] if "experiment_name" in df.columns else df["experiment_id"].astype(str))
    df["mlflow_experiment"] = name.astype(str)
    tag_exp = _tag(df, "qpp.experiment")
    tag_exp = tag_exp.where(tag_exp != "none", None)
    if named:
        df["experiment"] = _first(name.where(name.notna() & (name.astype(str) != ""), None), tag_exp, default="default")
    else:
        df["experiment"] = _first(tag_exp, df["mlflow_experiment"], default="default")
    df["preset"] = _first(_tag(df, "qpp.preset"), param(df, "algorithm.name"), default="unknown")
    df["map"] = _first(_tag(df, "qpp.map"), param(df, "map.name"), default="unknown")
    seed = _tag(df, "qpp.seed").where(lambda s: s.notna(), param(df, "seed"))
    df["seed"] = pd.to_numeric(seed, errors="coerce").astype("Int64")
    df["variant"] = variant_ids(df)

    conv = metric(df, "converged")
    e = metric(df, "episodes_to_convergence")
    converged = ((conv == 1) & e.notna()) | (conv.isna() & e.notna())
    censored = conv == 0
    df["outcome"] = np.where(converged, "converged", np.where(censored, "censored", "unknown"))
    df["episodes"] = e.where(converged)
    # where the run stopped: max_episodes, or earlier when train.max_total_steps (a step budget) ended it
    max_ep = pd.to_numeric(param(df, "train.max_episodes"), errors="coerce")
    ran = metric(df, "n_episodes")
    df["censor_at"] = ran.where(ran.notna(), max_ep).where(censored)

    df["excluded"] = np.where(df["status"] == "FINISHED", "", df["status"].fillna("UNKNOWN").astype(str))
    superseded = _tag(df, "qpp.superseded_by").notna() & (df["excluded"] == "")
    df.loc[superseded, "excluded"] = "superseded"
    ident = ["experiment", "preset", "map", "seed", "variant"]
    for p in IDENTITY_PARAMS:
        col = f"params.{p}"
        if col in df.columns:
            df[f"_id.{p}"] = df[col].astype(str)
            ident.append(f"_id.{p}")
    live = df[df["excluded"] == ""].sort_values("start_time", ascending=False, na_position="last")
    key = live[ident].astype(str).agg("\x1f".join, axis=1)
    older = live.index[key.duplicated(keep="first") & live["seed"].notna()]
    df.loc[older, "excluded"] = "superseded"
    df = df.drop(columns=[c for c in df.columns if c.startswith("_id.")])
    df["used"] = df["excluded"] == ""
    return df


class Store:
    """Series and artifacts of the runs of one tracking store, fetched on demand and cached."""

    def __init__(self, uri: str):
        self.uri = uri
        self._series: dict[tuple[str, str], pd.Series | None] = {}
        self._csv: dict[str, pd.DataFrame | None] = {}
        self._tmp = tempfile.TemporaryDirectory(prefix="qpp-report-artifacts-")

    def close(self) -> None:
        self._tmp.cleanup()

    @property
    def client(self):
        return _client(self.uri)

    def series(self, run_id: str, key: str, csv_name: str = "episodes.csv") -> pd.Series | None:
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
            table = self.episodes_csv(run_id, csv_name)
            column = key.split("/", 1)[-1]
            if table is not None and column in table.columns and "episode" in table.columns:
                out = pd.Series(pd.to_numeric(table[column], errors="coerce").to_numpy(float),
                                index=table["episode"].astype(int).to_numpy(), name=key)
        self._series[cache] = out
        return out

    def many(self, run_ids: Iterable[str], key: str) -> dict[str, pd.Series]:
        """`series` of several runs; runs without it are left out."""
        found = {}
        for run_id in run_ids:
            s = self.series(run_id, key)
            if s is not None and len(s):
                found[run_id] = s
        return found

    def artifact(self, run_id: str, path: str) -> Path | None:
        """A local copy of the run's artifact `path`, or None when it cannot be downloaded."""
        from qpp.report.md import slug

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

    def episodes_csv(self, run_id: str, name: str = "episodes.csv") -> pd.DataFrame | None:
        key = f"{run_id}/{name}"
        if key not in self._csv:
            path = self.artifact(run_id, name)
            try:
                self._csv[key] = pd.read_csv(path) if path is not None else None
            except (OSError, ValueError):
                self._csv[key] = None
        return self._csv[key]

