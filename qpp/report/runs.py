"""The runs frame: every run one row, normalised for the sections, and typed reads of its columns.

A runs frame has the columns of ``mlflow.search_runs`` (or `qpp.report.load.load_runs`): ``run_id``,
``experiment_id``, ``status``, ``start_time``, ``metrics.<key>`` (the last value), ``params.<key>`` and
``tags.<key>``. Tag, metric and series names are those of `qpp.tracking.schema`; params are the run's flattened
config keys. `normalize` adds the columns the sections use; `metric`, `param` and `tag` read one column, missing
or not; `map_params` rebuilds a run's map config from its params.

Which runs are used: FINISHED runs only; FAILED, KILLED and RUNNING runs (and deleted runs, which MLflow
hides) are excluded and counted; a FINISHED run tagged `schema.SUPERSEDED_BY` (an older run after a
``rerun=true``), or one of the same experiment, preset, map, scenario, variant and seed as a newer FINISHED
run, is excluded and counted as superseded. A run's variant (column ``variant``) is read from its params
and maps' contents (`qpp.report.variants.variant_columns`): runs of another config or map never supersede each other, and
`qpp.report.variants.select` then keeps one variant per experiment, preset and map.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from qpp.report.variants import variant_columns
from qpp.tracking import schema

__all__ = ["IDENTITY_PARAMS", "OUTCOMES", "OUTCOME_CONVERGED", "STATUSES", "map_params", "metric", "metric_column",
           "normalize", "param", "tag", "tag_column", "unflatten"]

STATUSES = ("FINISHED", "FAILED", "KILLED", "RUNNING", "SCHEDULED")
"""MLflow run statuses, in the order the header counts them."""

OUTCOME_CONVERGED = "converged"
"""The outcome of a run that converged (also the report's word for a count of such runs)."""
OUTCOMES = (OUTCOME_CONVERGED, "censored", "unknown")
"""A FINISHED run's convergence outcome; 'unknown' when its convergence metrics are missing."""

IDENTITY_PARAMS = ("map.scen_index", "map.scen_sample", "map.moves", "map.random.size", "map.random.density", "map.random.seed",
                   "map.perturb.seed", "map.perturb.cells", "map.kind", "map.size", "map.seed", "map.pair",
                   "map.diagonal_cost")
"""Params that tell apart runs of one experiment, preset, map name and seed (besides those)."""

_METRICS = frozenset((*schema.SUMMARY_METRICS, *schema.SCALED_LIMITS))


def metric_column(name: str) -> str:
    """``metrics.<name>`` of a summary metric of `schema.SUMMARY_METRICS`, also under `schema.SOURCE_PREFIX`
    (a transfer run's first phase); ValueError for any other name (a typo would read as a metric never logged)."""
    if name.removeprefix(schema.SOURCE_PREFIX) not in _METRICS:
        raise ValueError(f"{name!r} is not a summary metric of qpp.tracking.schema.SUMMARY_METRICS")
    return f"metrics.{name}"


def tag_column(name: str) -> str:
    """``tags.<name>`` of a tag of `qpp.tracking.schema`."""
    return f"tags.{name}"


def metric(frame: pd.DataFrame, name: str) -> pd.Series:
    """Summary metric `name` (`metric_column`) as floats, all NaN when the column is missing (an older schema)."""
    col = metric_column(name)
    if col not in frame.columns:
        return pd.Series(np.nan, index=frame.index, dtype=float)
    return pd.to_numeric(frame[col], errors="coerce").astype(float)



def total_updates(frame: pd.DataFrame, prefix: str = "") -> pd.Series:
    """All Q updates of each run: real, planning and chain (metrics q_updates + planning_updates, the latter 0 when
    absent; NaN where q_updates is not logged); `prefix` as in `metric_column` (a transfer run's first phase)."""
    return metric(frame, prefix + schema.Q_UPDATES) + metric(frame, prefix + schema.PLANNING_UPDATES).fillna(0.0)


def param(frame: pd.DataFrame, name: str) -> pd.Series:
    """``params.<name>`` as strings (None where missing; ``null`` params read as None)."""
    col = f"params.{name}"
    if col not in frame.columns:
        return pd.Series(None, index=frame.index, dtype=object)
    return frame[col].where(frame[col].notna() & (frame[col].astype(str) != "null"), None)


def tag(frame: pd.DataFrame, name: str) -> pd.Series:
    """Tag `name` as strings (None where missing or empty)."""
    col = tag_column(name)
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
      seed and its maps' contents, from its params and tags; '' without params), ``map_digest`` (the maps'
      contents, None where unknown: `qpp.report.variants.map_digests`);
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
    tag_exp = tag(df, schema.EXPERIMENT)
    tag_exp = tag_exp.where(tag_exp != "none", None)
    if named:
        df["experiment"] = _first(name.where(name.notna() & (name.astype(str) != ""), None), tag_exp, default="default")
    else:
        df["experiment"] = _first(tag_exp, df["mlflow_experiment"], default="default")
    df["preset"] = _first(tag(df, schema.PRESET), param(df, "algorithm.name"), default="unknown")
    df["map"] = _first(tag(df, schema.MAP), param(df, "map.name"), default="unknown")
    seed = tag(df, schema.SEED).where(lambda s: s.notna(), param(df, "seed"))
    df["seed"] = pd.to_numeric(seed, errors="coerce").astype("Int64")
    df["map_digest"], df["variant"] = variant_columns(df)

    conv = metric(df, schema.CONVERGED)
    e = metric(df, schema.EPISODES_TO_CONVERGENCE)
    converged = ((conv == 1) & e.notna()) | (conv.isna() & e.notna())
    censored = conv == 0
    df["outcome"] = np.where(converged, OUTCOME_CONVERGED, np.where(censored, "censored", "unknown"))
    df["episodes"] = e.where(converged)
    # where the run stopped: max_episodes, or earlier when train.max_total_steps (a step budget) ended it
    max_ep = pd.to_numeric(param(df, "train.max_episodes"), errors="coerce")
    ran = metric(df, schema.N_EPISODES)
    df["censor_at"] = ran.where(ran.notna(), max_ep).where(censored)

    df["excluded"] = np.where(df["status"] == "FINISHED", "", df["status"].fillna("UNKNOWN").astype(str))
    superseded = tag(df, schema.SUPERSEDED_BY).notna() & (df["excluded"] == "")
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
    # one order whatever the store returns (SQLite in insertion order, a server newest first): bootstrap
    # intervals resample the runs in this order, so the same runs give the same report from any store
    order = ["experiment", "preset", "map", "seed", *[f"params.{p}" for p in IDENTITY_PARAMS], "start_time", "run_id"]
    return df.sort_values([c for c in order if c in df.columns], kind="stable", na_position="last")


def unflatten(row: pd.Series, prefix: str) -> dict:
    """The params of `row` under `prefix` ('map.', 'algorithm.') as a nested dict of YAML-parsed values."""
    import yaml

    out: dict = {}
    for col, value in row.items():
        if not isinstance(col, str) or not col.startswith("params." + prefix) or value is None:
            continue
        if isinstance(value, float) and math.isnan(value):
            continue
        keys = col[len("params." + prefix):].split(".")
        text = str(value)
        try:
            parsed = None if text == "null" else yaml.safe_load(text)
        except yaml.YAMLError:
            parsed = text
        node = out
        for k in keys[:-1]:
            if node.get(k) in (None, {}):  # a null parent (map.random: null) beside its own keys
                node[k] = {}
            node = node[k]
            if not isinstance(node, dict):  # metadata under a set value (map.scen.index beside map.scen: FILE)
                break
        if not isinstance(node, dict):
            continue
        if isinstance(node.get(keys[-1]), dict) and parsed in (None, {}):
            continue  # the parent's null or {} param never hides the keys under it
        node[keys[-1]] = parsed
    return out


def map_params(row: pd.Series) -> dict | None:
    """The run's map config rebuilt from its ``map.`` params (for `qpp.maps.load_map`); None when the params
    hold only a hash of an ASCII layout (its ``config.yaml`` artifact has the layout)."""
    cfg = unflatten(row, "map.")
    if str(cfg.get("layout") or "").startswith("sha256:"):
        return None
    return cfg
