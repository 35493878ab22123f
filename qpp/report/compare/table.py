"""A comparison's numbers: one `Row` per variant of a group (a map, a map family, or all maps), each beside the
baseline of its group, and the declared columns that show them (`COLUMNS`, one `Column` each).

Episodes to convergence are summarised over converged runs (`qpp.report.summary.variant_stats`); censored runs
are counted and shown at their cap. Against the baseline: the ratio of the means of converged runs with its
bootstrap 95% interval, the two-sided Mann-Whitney p over every run (censored runs ranked above all converged
ones), and the probability of improvement P(variant < baseline) (rliable; censored runs worse than any
converged one, tied with each other). docs/comparisons.md defines each.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import pandas as pd

from qpp.report import stats
from qpp.report.context import Context
from qpp.report.md import esc, fmt, fmt_ci, fmt_p
from qpp.report.runs import OUTCOME_CONVERGED, tag
from qpp.report.summary import VariantStats, converged_text, known_text, optimal_text, variant_stats, with_criterion
from qpp.tracking import schema

__all__ = ["COLUMNS", "Column", "Row", "group_rows", "information_of", "register_column"]


@dataclass
class Row:
    """One variant of one group, beside the group's baseline."""

    group: str
    label: str
    v: VariantStats
    updates: tuple[float, int]
    """Mean Q updates per run, real steps, chains and backtracking (q_updates) plus planning (planning_updates)."""
    information: str
    """The runs' information class (tag qpp.information, else from their params; '' when neither)."""
    baseline: bool = False
    control: bool = False
    ratio: float = math.nan
    ratio_ci: tuple[float, float] = (math.nan, math.nan)
    p: float = math.nan
    p_improvement: float = math.nan


@dataclass(frozen=True)
class Column:
    """One column of a comparison table: its header, its markdown cell and its CSV fields."""

    header: str
    cell: Callable[[Row], str]
    record: Callable[[Row], Mapping[str, object]]


def information_of(runs: pd.DataFrame) -> str:
    """The runs' information class: tag qpp.information, else (runs logged before it) `qpp.switches.information_class`
    of their algorithm params; '' for runs without either."""
    from qpp.switches import information_class

    tagged = tag(runs, schema.INFORMATION)
    values = set(tagged.dropna().astype(str))
    todo = runs[tagged.isna()]
    if len(todo) and "params.algorithm.name" in todo.columns:
        firsts = todo.drop_duplicates("variant") if "variant" in todo.columns else todo
        values |= {information_class(row) for row in firsts.filter(like="params.algorithm.").to_dict("records")
                   if pd.notna(row.get("params.algorithm.name"))}
    return ", ".join(sorted(values))


def _row(ctx: Context, runs: pd.DataFrame, group: str, label: str, seed_label: str, control: bool = False) -> Row:
    v = variant_stats(ctx, runs, label, seed_label)
    return Row(group=group, label=label, v=v, updates=v.updates, information=information_of(runs),
               control=control)


def _against(ctx: Context, row: Row, base: Row, seed_label: str) -> None:
    """Fill `row`'s columns against the baseline `base` (nothing for the baseline itself)."""
    if row is base:
        row.baseline = True
        return
    a, b = row.v, base.v
    if a.summary.converged and b.summary.converged:
        row.ratio = a.summary.mean / b.summary.mean
    row.ratio_ci = stats.bootstrap_ratio_ci(a.values, b.values, ctx.n_boot, ctx.rng(seed_label, row.label, "ratio"))
    row.p = stats.mann_whitney_ranked(a.values, a.summary.censored, b.values, b.summary.censored)[1]
    row.p_improvement = stats.probability_of_improvement(a.values, a.summary.censored, b.values, b.summary.censored)


def group_rows(ctx: Context, runs: pd.DataFrame, by: str, baseline: str | None, seed_label: str,
               criterion: str | None = None, controls: Mapping[str, pd.DataFrame] | None = None
               ) -> dict[str, list[Row]]:
    """Per value of column `by` of `runs` (task, family, or a constant): a Row per label (the baseline first,
    then by label), controls (label -> their runs, matched on `by`) last; every row against the baseline."""
    if criterion:
        runs = with_criterion(runs, criterion)
    out: dict[str, list[Row]] = {}
    for group, part in runs.groupby(by, sort=True):
        group = str(group)
        names = sorted(part["label"].unique(), key=lambda x: (x != baseline, x))
        rows = [_row(ctx, part[part["label"] == n], group, str(n), f"{seed_label}/{group}") for n in names]
        for name, extra in (controls or {}).items():
            mine = extra[extra[by].astype(str) == group]
            if criterion:
                mine = with_criterion(mine, criterion)
            if len(mine):
                rows.append(_row(ctx, mine, group, name, f"{seed_label}/{group}/control", control=True))
        base = next((r for r in rows if r.label == baseline and not r.control), None)
        if base is not None:
            for r in rows:
                _against(ctx, r, base, f"{seed_label}/{group}")
        out[group] = rows
    return out


def _vs(fn: Callable[[Row], str]) -> Callable[[Row], str]:
    return lambda r: "–" if r.baseline else fn(r)


COLUMNS: dict[str, Column] = {
    "runs": Column("runs", lambda r: str(r.v.n), lambda r: {"runs": r.v.n}),
    schema.CONVERGED: Column(OUTCOME_CONVERGED, lambda r: converged_text(r.v), lambda r: {
        OUTCOME_CONVERGED: r.v.summary.converged, "censored": r.v.summary.censored,
        "censored_at": ";".join(f"{c:g}" for c in r.v.censor_at)}),
    "mean": Column("mean", lambda r: fmt(r.v.summary.mean), lambda r: {"mean": r.v.summary.mean}),
    "sd": Column("SD", lambda r: fmt(r.v.summary.sd), lambda r: {"sd": r.v.summary.sd}),
    "median": Column("median", lambda r: fmt(r.v.summary.median, 1), lambda r: {"median": r.v.summary.median}),
    "ci": Column("95% CI of mean", lambda r: fmt_ci(r.v.summary.ci),
                 lambda r: {"ci_lo": r.v.summary.ci[0], "ci_hi": r.v.summary.ci[1]}),
    "optimal": Column("optimal path", lambda r: optimal_text(r.v),
                      lambda r: {"optimal_paths": r.v.optimal[0], "optimal_known": r.v.optimal[1]}),
    schema.PATH_OVER_OPTIMAL: Column("mean path / optimal", lambda r: known_text(r.v.over_optimal, r.v.n, 3),
                                     lambda r: {schema.PATH_OVER_OPTIMAL: r.v.over_optimal[0]}),
    schema.ENV_STEPS: Column("mean env steps", lambda r: known_text(r.v.env_steps, r.v.n, 0),
                             lambda r: {schema.ENV_STEPS: r.v.env_steps[0]}),
    "updates": Column("mean Q updates (incl. planning)", lambda r: known_text(r.updates, r.v.n, 0),
                      lambda r: {"updates": r.updates[0]}),
    schema.TRAIN_SECONDS: Column("mean train s", lambda r: known_text(r.v.train_seconds, r.v.n, 3),
                                 lambda r: {schema.TRAIN_SECONDS: r.v.train_seconds[0]}),
    "information": Column("information", lambda r: esc(r.information) or "–",
                          lambda r: {"information": r.information}),
    "ratio": Column("mean / baseline's", _vs(lambda r: fmt(r.ratio, 3)), lambda r: {"ratio": r.ratio}),
    "ratio_ci": Column("95% CI of ratio", _vs(lambda r: fmt_ci(r.ratio_ci, 3)),
                       lambda r: {"ratio_ci_lo": r.ratio_ci[0], "ratio_ci_hi": r.ratio_ci[1]}),
    "p": Column("Mann-Whitney p", _vs(lambda r: fmt_p(r.p)), lambda r: {"p": r.p}),
    "p_improvement": Column("P(fewer episodes than baseline)", _vs(lambda r: fmt(r.p_improvement, 3)),
                            lambda r: {"p_improvement": r.p_improvement}),
}
"""Every column a comparison can declare, in the default order (`qpp.config.report.COLUMNS`)."""


def register_column(name: str, column: Column) -> None:
    """Add a column that comparisons can declare by `name` (a new statistic or class of information)."""
    COLUMNS[name] = column
