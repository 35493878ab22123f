"""`qpp.runs`: the runs of one or more experiments as one tidy pandas DataFrame, a row per run, for ad-hoc analysis.

    import qpp
    df = qpp.runs("table1")                                  # the embedded store of this checkout
    df = qpp.runs(["table1", "table1_alpha"], uri="sqlite:////abs/mlflow.db")
    df.groupby(["variant_label", "map"])["episodes_to_convergence"].describe()

Columns, in this order:

* ``run_id``, ``run_name``, ``status``, ``experiment`` (the MLflow experiment), ``start_time``, ``end_time``
  (pandas timestamps, UTC);
* ``variant_label`` (tag ``qpp.variant_label``, or computed from the params of a run logged before labels
  existed, `qpp.variant.readable_label`), ``variant`` (the id), ``preset``, ``map``, ``seed`` (an int);
* every summary metric under its schema name (`qpp.tracking.schema.SUMMARY_METRICS`: ``episodes_to_convergence``
  is NaN for a censored run, ``converged`` and the other ``converged*`` are booleans), and any other metric a run
  logged at one step (``source/...`` of a transfer run); the per-episode series are not here: they are in each
  run's ``episodes.csv.gz`` artifact;
* every param under its flattened config key (``algorithm.alpha``, ``train.max_episodes``), parsed: numbers as
  numbers, ``true``/``false`` as booleans, ``null`` as missing;
* every tag under its own name (``qpp.overrides``, ``qpp.map_family``, ``qpp.information``, ``mlflow.note.content``).

Deleted runs are left out; runs of every status are in (filter on ``status``).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from qpp.errors import QppError
from qpp.tracking import schema

__all__ = ["RunsError", "runs"]

FIRST = ("run_id", "run_name", "status", "experiment", "start_time", "end_time", "variant_label", "variant",
         "preset", "map", "seed")
"""The leading columns, in order."""

SHORT = {schema.VARIANT: "variant", schema.PRESET: "preset", schema.MAP: "map"}
"""Tags that also get a short column of their own."""


class RunsError(QppError):
    """An experiment the store does not have, or a store that cannot be read (one line)."""


def default_uri() -> str:
    """The default store: what the entry points were given (``QPP_DEFAULT_STORE``), else ``mlflow.db`` at the root
    of the checkout that holds this package, else in the current folder."""
    from qpp.tracking.uri import DEFAULT_STORE_VAR, default_store_uri, resolve_uri

    if os.environ.get(DEFAULT_STORE_VAR, "").strip():
        return default_store_uri()
    root = Path(__file__).resolve().parent.parent
    base = root if (root / "conf" / "config.yaml").is_file() else Path.cwd()
    return resolve_uri(str(base / "mlflow.db"))


def _value(text: str) -> Any:
    """A param as a number, boolean or None where it reads as one (as it was typed in the config), else its text."""
    if text in ("null", "None", ""):
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _row(run: Any, experiment: str, conf_dir: Any) -> dict[str, Any]:
    from qpp.tracking.ui_notes import run_label

    tags, params, metrics = run.data.tags, run.data.params, run.data.metrics
    seed = params.get("seed", tags.get(schema.SEED))
    row: dict[str, Any] = {
        "run_id": run.info.run_id, "run_name": run.info.run_name, "status": run.info.status,
        "experiment": experiment, "start_time": run.info.start_time, "end_time": run.info.end_time,
        "variant_label": run_label(run, conf_dir), "seed": int(seed) if seed is not None and seed.isdigit() else None,
    }
    for tag, name in SHORT.items():
        row[name] = tags.get(tag)
    for key, value in metrics.items():
        if not key.startswith((schema.TRAIN_PREFIX, schema.SOURCE_PREFIX + schema.TRAIN_PREFIX)):
            row[key] = value
    for key, value in params.items():
        if key != "seed":
            row[key] = _value(value)
    for key, value in tags.items():
        row.setdefault(key, value)
    return row


def runs(experiment: str | Iterable[str], uri: str | None = None, conf_dir: str | Path | None = None) -> Any:
    """The runs of `experiment` (an MLflow experiment name, or several) in the store at `uri` (None:
    `default_uri`) as one DataFrame, a row per run (see the module doc for its columns), in start order.
    `conf_dir`: the conf/ folder labels of older runs are computed from (None: this checkout's). A RunsError
    names an experiment the store does not have."""
    import pandas as pd
    from mlflow.entities import ViewType

    from qpp import tracking
    from qpp.tracking.ui_notes import search_all
    from qpp.tracking.uri import resolve_uri, sqlite_path

    names = [experiment] if isinstance(experiment, str) else list(experiment)
    uri = resolve_uri(uri) if uri is not None else default_uri()
    db = sqlite_path(uri)
    if db is not None and not db.is_file():
        raise RunsError(f"no tracking store at {db}")
    client = tracking.client(uri)
    rows = []
    for name in names:
        exp = client.get_experiment_by_name(name)
        if exp is None or exp.lifecycle_stage != "active":
            known = sorted(e.name for e in client.search_experiments(view_type=ViewType.ACTIVE_ONLY))
            raise RunsError(f"no experiment {name!r} in {uri} (its experiments: {', '.join(known) or 'none'})")
        rows += [_row(r, name, conf_dir) for r in search_all(client, exp.experiment_id)]
    frame = pd.DataFrame(rows)
    if frame.empty:
        return pd.DataFrame(columns=list(FIRST))
    for col in ("start_time", "end_time"):
        frame[col] = pd.to_datetime(frame[col], unit="ms", utc=True)
    frame["seed"] = frame["seed"].astype("Int64")
    for col in [c for c in frame.columns if str(c).startswith(schema.CONVERGED)]:
        frame[col] = frame[col].map(lambda v: None if pd.isna(v) else bool(v)).astype("boolean")
    metrics = [c for c in schema.SUMMARY_METRICS if c in frame.columns]
    rest = [c for c in frame.columns if c not in FIRST and c not in metrics]
    return frame[[*FIRST, *metrics, *rest]].sort_values("start_time", kind="stable").reset_index(drop=True)
