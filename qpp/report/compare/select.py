"""Which runs a comparison reads, how they are named and grouped, and which variant is the baseline.

* `labels`: each run's readable variant label (``q``, ``q[alpha=0.25]``): tag qpp.variant_label, else the same
  label computed from its params (runs logged before labels existed).
* `comparison_runs`: the used runs of a comparison's experiments that pass its filters, with columns ``label``,
  ``family`` (tag qpp.map_family, else the map), ``task`` (the map, plus the identity params that differ among
  its runs, e.g. ``maze-32-32-2 (moves=8)``) and ``problem`` (the family with its move set).
* `baseline_of`: the declared baseline (a preset or a label), else report.baseline, else ``q`` when present,
  else the variant with most runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from qpp import variant
from qpp.report.runs import IDENTITY_PARAMS, param, tag, tag_column
from qpp.report.variants import run_params
from qpp.tracking import schema

__all__ = ["DEFAULT_BASELINE", "baseline_of", "comparison_runs", "labels", "problems", "task_names"]

DEFAULT_BASELINE = "q"
"""The baseline when neither the comparison nor report.baseline names one and its runs have it."""


NOT_LABELLED = ("map.", "experiment.transfer.")
"""Param prefixes a label never depends on (the map has its own column, and so has a transfer's source map)."""


def labels(runs: pd.DataFrame, conf_dir: str | Path | None = None) -> pd.Series:
    """Each run's readable variant label: tag qpp.variant_label, else the same label computed from its params
    (`qpp.variant.readable_label`, once per config without its map keys; `conf_dir`: the conf/ folder it reads
    the presets from, None: its default), else (a run without config params) its preset."""
    tagged = tag(runs, schema.VARIANT_LABEL)
    out = tagged.copy()
    todo = runs[tagged.isna()]
    if len(todo) and "params.algorithm.name" in todo.columns:
        cols = [c for c in todo.columns if c.startswith("params.") and not c[7:].startswith(NOT_LABELLED)]
        key = todo[cols].astype(str).agg("\x1f".join, axis=1)
        found: dict[str, str] = {}
        for k, preset, row in zip(key, todo["preset"], todo.filter(like="params.").to_dict("records")):
            if k not in found:
                found[k] = variant.readable_label(run_params(row), conf_dir=conf_dir, preset=str(preset))
        out.loc[todo.index] = key.map(found)
    return out.where(out.notna(), runs["preset"]).astype(str)


def task_names(runs: pd.DataFrame) -> pd.Series:
    """The task of each run: its map, and the identity params (moves, scenario, map seed...) that differ among the
    runs of that map, e.g. ``room-32-32-4 (moves=8)``."""
    out = runs["map"].astype(str).copy()
    for m, part in runs.groupby("map", sort=False):
        cols = [f"params.{p}" for p in IDENTITY_PARAMS if f"params.{p}" in part.columns
                and part[f"params.{p}"].astype(str).nunique() > 1]
        if not cols:
            continue
        text = part[cols].astype(str).apply(
            lambda r: ", ".join(f"{c.split('.')[-1]}={v}" for c, v in r.items()), axis=1)
        out.loc[part.index] = f"{m} (" + text + ")"
    return out


def _keep(runs: pd.DataFrame, column: str, wanted: Sequence[str] | None) -> pd.DataFrame:
    return runs if wanted is None else runs[runs[column].astype(str).isin([str(w) for w in wanted])]


def comparison_runs(used: pd.DataFrame, cmp, conf_dir: str | Path | None = None,
                    controls: bool = False) -> pd.DataFrame:
    """The runs of `used` (the report's used runs) that comparison `cmp` reads, with label, family and task; the
    runs of its declared controls (by preset or label) are left out unless `controls`: they are no variant."""
    runs = used[used["experiment"].isin(cmp.experiments)].copy()
    runs["label"] = labels(runs, conf_dir)
    named = [str(c.get("variant")) for c in cmp.controls]
    if named and not controls:
        runs = runs[~runs["preset"].isin(named) & ~runs["label"].isin(named)]
    family_col = tag_column(schema.MAP_FAMILY)
    family = runs[family_col] if family_col in runs.columns else pd.Series(None, index=runs.index, dtype=object)
    runs["family"] = family.where(family.notna(), runs["map"]).astype(str)
    for column, wanted in (("preset", cmp.preset), ("label", cmp.variant), ("map", cmp.map),
                           ("family", cmp.map_family)):
        runs = _keep(runs, column, wanted)
    runs["task"] = task_names(runs) if len(runs) else pd.Series(dtype=object)
    runs["problem"] = problems(runs) if len(runs) else pd.Series(dtype=object)
    return runs


def problems(runs: pd.DataFrame) -> pd.Series:
    """Each run's problem: its map family, with its move set when the runs have several (``room-32-32-4 (8
    moves)``): the tables per map family and rliable's tasks."""
    moves = param(runs, "map.moves").fillna("4").astype(str)
    if moves.nunique() <= 1:
        return runs["family"].astype(str)
    return runs["family"].astype(str) + " (" + moves + " moves)"


def baseline_of(runs: pd.DataFrame, declared: str | None, report_default: str | None) -> str | None:
    """The label of the baseline among `runs` (column ``label``): the comparison's own choice, else
    report.baseline, else q, else the label with most runs (ties: by name). A preset names its plain label (or,
    when the preset has only labelled variants, its most common one). None when `runs` is empty or the named
    baseline has no runs."""
    if runs.empty:
        return None
    counts = runs["label"].value_counts()
    wanted = declared or report_default
    for name in ([wanted] if wanted else [DEFAULT_BASELINE]):
        if name in counts.index:
            return str(name)
        own = runs.loc[runs["preset"] == name, "label"]
        if len(own):
            return str(own.value_counts().sort_index().idxmax())
        if wanted:
            return None
    return str(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))[0][0])
