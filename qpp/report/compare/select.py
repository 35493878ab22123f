"""Which runs a comparison reads, how they are named and grouped, and which variant is the baseline.

* `labels`: each run's readable variant label: tag qpp.variant_label, else the label the report's variant
  selection gave it (`qpp.report.variants.select`), else its preset, followed by the keys in which its variant
  differs from the preset's most common variant of the same experiment config when there are several.
* `comparison_runs`: the used runs of a comparison's experiments that pass its filters, with columns ``label``,
  ``family`` (tag qpp.map_family, else the map), ``task`` (the map, plus the identity params that differ among
  its runs, e.g. ``maze-32-32-2 (moves=8)``) and ``problem`` (the family with its move set).
* `baseline_of`: the declared baseline (a preset or a label), else report.baseline, else ``q`` when present,
  else the variant with most runs.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from qpp import variant
from qpp.report.runs import IDENTITY_PARAMS, param, tag, tag_column
from qpp.report.variants import run_params
from qpp.tracking import schema

__all__ = ["DEFAULT_BASELINE", "baseline_of", "comparison_runs", "labels", "problems", "task_names"]

DEFAULT_BASELINE = "q"
"""The baseline when neither the comparison nor report.baseline names one and its runs have it."""


NOT_LABELLED = ("map.", "experiment.transfer.")
"""Variant keys a label leaves out: the map has its own column, and so has a transfer's source map."""


def _own(params: dict[str, str]) -> dict[str, str]:
    return {k: v for k, v in variant.variant_params(params).items() if not k.startswith(NOT_LABELLED)}


def labels(runs: pd.DataFrame) -> pd.Series:
    """Each run's readable variant label (see the module doc): a preset whose runs of one experiment config (tag
    qpp.experiment: a sweep kept apart with tracking.experiment=NAME is still its experiment's) hold one config,
    the map left out, is named plainly; with several, its most common config is, and the others add the keys in
    which they differ and their variant id's first characters."""
    tagged = tag(runs, schema.VARIANT_LABEL)
    selected = runs["variant_label"] if "variant_label" in runs.columns else runs["preset"]
    out = tagged.where(tagged.notna(), selected.where(selected != runs["preset"], None))
    todo = runs[out.isna()]
    firsts = todo.drop_duplicates("variant")
    own = {v: _own(run_params(r)) for v, r in zip(firsts["variant"], firsts.filter(like="params.").to_dict("records"))}
    config = todo["variant"].map(lambda v: repr(sorted(own[v].items())))
    declared_by = tag(todo, schema.EXPERIMENT).fillna(todo["experiment"]).astype(str)
    for (_, preset), part in todo.groupby([declared_by, todo["preset"]], sort=False):
        kinds = config[part.index]
        if kinds.nunique() <= 1:
            out.loc[part.index] = str(preset)
            continue
        common = kinds.value_counts().index[0]
        reference = own[part.loc[kinds == common, "variant"].iloc[0]]
        for kind, rows in part.groupby(kinds, sort=False):
            mine = own[rows["variant"].iloc[0]]
            diff = {k: mine.get(k, "default") for k in sorted(set(mine) | set(reference))
                    if mine.get(k) != reference.get(k)}
            out.loc[rows.index] = (str(preset) if kind == common else
                                   f"{variant.label(str(preset), diff)} #{str(rows['variant'].iloc[0])[:6]}")
    return out.astype(str)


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


def comparison_runs(used: pd.DataFrame, cmp) -> pd.DataFrame:
    """The runs of `used` (the report's used runs) that comparison `cmp` reads, with label, family and task."""
    runs = used[used["experiment"].isin(cmp.experiments)].copy()
    runs["label"] = labels(runs)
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
