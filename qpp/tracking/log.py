"""Logging a run's params, tags, metrics and series: batched, None and NaN left out.

``log_metric`` costs ~7 ms a call and ``log_batch`` ~70 us a value on SQLite: a run's metric rows
(:func:`metric_rows`, :func:`series_rows`) go into a SQL store as one bulk insert (`qpp.tracking._mlflow`),
elsewhere through ``log_batch`` in chunks of 1000 (:func:`log_rows`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Mapping
from typing import Any

from qpp.tracking import _mlflow

Row = tuple[str, float, int, int]
"""A metric value as logged: (key, value, timestamp in ms, step)."""

def _chunks(items: list, size: int) -> Iterator[list]:
    for i in range(0, len(items), size):
        yield items[i: i + size]


def log_params(c: Any, run_id: str, params: Mapping[str, str], tags: Mapping[str, str] | None = None) -> None:
    """Params (and tags) in batches of 100, MLflow's limit per log_batch; a new run's params on a SQL store in one
    bulk insert (`_mlflow.insert_params`)."""
    from mlflow.entities import Param, RunTag

    values = {k: str(v)[:6000] for k, v in params.items()}
    if not values or not _mlflow.insert_params(c, run_id, values):
        for chunk in _chunks([Param(k, v) for k, v in values.items()], 100):
            c.log_batch(run_id, params=chunk, synchronous=True)
    if tags:
        for chunk in _chunks([RunTag(k, str(v)[:8000]) for k, v in tags.items()], 100):
            c.log_batch(run_id, tags=chunk, synchronous=True)


def _finite(value: Any) -> bool:
    try:
        return value is not None and math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


def metric_rows(metrics: Mapping[str, Any], step: int = 0, ts: int | None = None) -> list[Row]:
    """(key, value, timestamp, step) rows of scalar metrics; None and NaN values are left out."""
    ts = int(time.time() * 1000) if ts is None else ts
    return [(k, float(v), ts, step) for k, v in metrics.items() if _finite(v)]


def series_rows(series: Mapping[str, Any], steps: Any, prefix: str = "", ts: int | None = None) -> list[Row]:
    """(key, value, timestamp, step) rows of per-episode series ``<prefix><name>``, step = `steps[i]`;
    NaN entries are skipped."""
    ts = int(time.time() * 1000) if ts is None else ts
    steps = [int(s) for s in steps]
    rows = []
    for name, values in series.items():
        key = prefix + name
        for step, value in zip(steps, values):
            value = float(value)
            if math.isfinite(value):
                rows.append((key, value, ts, step))
    return rows


def log_metric_rows(c: Any, run_id: str, rows: list[Row]) -> None:
    """Log (key, value, timestamp, step) rows: one bulk insert on a SQL store (`_mlflow.insert_metrics`), else
    (a server, a name MLflow refuses, a value already stored) log_batch in chunks of 1000."""
    if not rows:
        return
    if _mlflow.insert_metrics(c, run_id, rows):
        return
    from mlflow.entities import Metric

    for chunk in _chunks([Metric(*row) for row in rows], 1000):
        c.log_batch(run_id, metrics=chunk, synchronous=True)


def log_rows(c: Any, run_id: str, rows: list[Row]) -> int:
    """Log `metric_rows`/`series_rows` together (one bulk insert on a SQL store); returns the row count."""
    log_metric_rows(c, run_id, rows)
    return len(rows)


def log_metrics(c: Any, run_id: str, metrics: Mapping[str, Any], step: int = 0) -> None:
    """Scalar metrics in one batch; None and NaN values are left out (never logged as 0 or NaN)."""
    log_metric_rows(c, run_id, metric_rows(metrics, step))


def log_series(c: Any, run_id: str, series: Mapping[str, Any], steps: Any, prefix: str = "") -> int:
    """Per-episode series ``<prefix><name>`` with step = `steps[i]`; returns the number of values logged.

    NaN entries are skipped (for example greedy_path_length of an episode whose greedy path missed the
    goal)."""
    return log_rows(c, run_id, series_rows(series, steps, prefix))
