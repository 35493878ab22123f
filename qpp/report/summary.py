"""Per-variant statistics and the cells that show them: what the sections compute from a variant's runs.

`variant_stats` summarises one variant's runs (episodes to convergence over converged runs, censored and
unknown runs counted, path and cost metrics); `with_criterion` re-scores runs under one of docs/readings.md §2's
convergence criteria; the ``*_text`` helpers format the cells the tables share.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from qpp.report import stats
from qpp.report.context import Context
from qpp.report.md import esc, fmt, fmt_int, table
from qpp.paper import TableSpec
from qpp.report.runs import OUTCOME_CONVERGED, metric, metric_column, param, total_updates
from qpp.report.variants import differing_keys
from qpp.tracking import schema

__all__ = ["COST_HEADERS", "CRITERIA", "VariantStats", "converged_text", "cost_cells", "cost_record", "differing_text", "known_text", "optimal_text",
           "others_lines", "ratio", "representative_run", "seeds_text", "stats_cells", "stop_episodes", "table_runs",
           "variant_stats", "with_criterion"]

CRITERIA = ("length", "identical", "optimal")
"""docs/readings.md §2's convergence criteria, the headline first."""


def _mean_known(values: pd.Series) -> tuple[float, int]:
    v = values.dropna()
    return (float(v.mean()) if len(v) else math.nan, int(len(v)))


@dataclass
class VariantStats:
    """Episodes to convergence and the run-quality metrics of one variant's runs."""

    preset: str
    runs: pd.DataFrame
    summary: stats.Summary
    values: np.ndarray
    """Episodes to convergence of the converged runs."""
    censor_at: list[float]
    """The caps (max_episodes) of the censored runs, distinct values."""
    optimal: tuple[int, int]
    """(runs whose final greedy path is optimal, runs with the metric)."""
    over_optimal: tuple[float, int]
    """(mean path length over optimal length, runs where it is defined: greedy path reaches the goal)."""
    train_seconds: tuple[float, int]
    env_steps: tuple[float, int]
    planning_updates: tuple[float, int]
    updates: tuple[float, int]
    """Mean of all Q updates a run: q_updates (real steps, chains, sweeps, fields) plus planning_updates (0 when
    absent), over the runs that logged q_updates."""
    missing: list[str]
    """Summary metrics that some of these runs do not have at all (an older schema)."""

    @property
    def n(self) -> int:
        return self.summary.n


def variant_stats(ctx: Context, runs: pd.DataFrame, preset: str, label: str,
                  prefix: str = "") -> VariantStats:
    """Statistics of `runs` (one variant); `prefix` `schema.SOURCE_PREFIX` reads the first phase of a transfer run."""
    runs = runs.copy()
    if prefix:
        conv = metric(runs, prefix + schema.CONVERGED)
        e = metric(runs, prefix + schema.EPISODES_TO_CONVERGENCE)
        converged = ((conv == 1) & e.notna()) | (conv.isna() & e.notna())
        runs["outcome"] = np.where(converged, OUTCOME_CONVERGED, np.where(conv == 0, "censored", "unknown"))
        runs["episodes"] = e.where(converged)
        cap = runs["censor_at"].where(runs["censor_at"].notna(), metric(runs, prefix + schema.N_EPISODES))
        runs["censor_at"] = cap.where(runs["outcome"] == "censored")
    values = runs.loc[runs["outcome"] == OUTCOME_CONVERGED, "episodes"].to_numpy(float)
    censored = int((runs["outcome"] == "censored").sum())
    unknown = int((runs["outcome"] == "unknown").sum())
    summary = stats.summarize(values, censored, unknown, ctx.n_boot, ctx.rng(label, preset, prefix, "mean"))
    caps = sorted(set(pd.to_numeric(runs["censor_at"], errors="coerce").dropna().tolist()))
    missing = []
    for name in (schema.CONVERGED, schema.PATH_OPTIMAL, schema.PATH_OVER_OPTIMAL, schema.TRAIN_SECONDS,
                 schema.ENV_STEPS):
        if metric_column(prefix + name) not in runs.columns:
            missing.append(prefix + name)
    opt = metric(runs, prefix + schema.PATH_OPTIMAL)
    return VariantStats(
        preset=preset, runs=runs, summary=summary, values=values, censor_at=caps,
        optimal=(int((opt == 1).sum()), int(opt.notna().sum())),
        over_optimal=_mean_known(metric(runs, prefix + schema.PATH_OVER_OPTIMAL)),
        train_seconds=_mean_known(metric(runs, prefix + schema.TRAIN_SECONDS)),
        env_steps=_mean_known(metric(runs, prefix + schema.ENV_STEPS)),
        planning_updates=_mean_known(metric(runs, prefix + schema.PLANNING_UPDATES)),
        updates=_mean_known(total_updates(runs, prefix)),
        missing=missing,
    )


def with_criterion(runs: pd.DataFrame, criterion: str) -> pd.DataFrame:
    """`runs` with ``outcome``, ``episodes`` and ``censor_at`` recomputed for one convergence criterion.

    Runs of an older schema without the criterion's metrics get outcome 'unknown' (counted, never averaged).
    """
    out = runs.copy()
    conv = metric(out, schema.converged_metric(criterion))
    e = metric(out, schema.e_star_metric(criterion))
    converged = (conv == 1) & e.notna()
    censored = conv == 0
    out["outcome"] = np.where(converged, OUTCOME_CONVERGED, np.where(censored, "censored", "unknown"))
    out["episodes"] = e.where(converged)
    ran = metric(out, schema.N_EPISODES)
    max_ep = pd.to_numeric(param(out, "train.max_episodes"), errors="coerce")
    out["censor_at"] = ran.where(ran.notna(), max_ep).where(censored)
    return out


def ratio(imp: VariantStats, base: VariantStats) -> float:
    """Mean episodes of `imp` over `base`'s (converged runs); NaN when either has none converged."""
    if imp.summary.converged and base.summary.converged:
        return imp.summary.mean / base.summary.mean
    return math.nan


def table_runs(ctx: Context, spec: TableSpec) -> pd.DataFrame:
    """The used runs of a paper table: its experiment, on its map, of its presets."""
    runs = ctx.experiment(spec.key)
    return runs[(runs["map"] == spec.map) & runs["preset"].isin(spec.presets)]


def converged_text(v: VariantStats) -> str:
    """E.g. "48/50 converged; 2 censored at 2000" (and runs without convergence metrics)."""
    s = v.summary
    text = f"{s.converged}/{s.n} converged"
    if s.censored:
        caps = ", ".join(fmt_int(c) for c in v.censor_at) or "?"
        text += f"; {s.censored} censored at {caps}"
    if s.unknown:
        text += f"; {s.unknown} without convergence metrics"
    return text


def known_text(value: tuple[Any, int], n: int, digits: int = 2, what: str = "") -> str:
    """A mean over the runs that have it, with "(k of n runs)" when some do not."""
    mean, k = value
    text = fmt(mean, digits)
    if k < n:
        text += f" ({k} of {n} runs{what})"
    return text


COST_HEADERS = ("mean env steps", "mean Q updates (incl. planning)", "mean train s")
"""The cost axes beside episodes in every comparison table: environment steps, all Q updates, train seconds."""


def cost_cells(v: VariantStats) -> list[str]:
    """The cells under COST_HEADERS: means over the runs that logged each, "(k of n runs)" when some did not."""
    return [known_text(v.env_steps, v.n, 0), known_text(v.updates, v.n, 0), known_text(v.train_seconds, v.n, 3)]


def cost_record(v: VariantStats) -> dict[str, float]:
    """The CSV fields of the cost axes: env_steps, updates (all Q updates), train_seconds."""
    return {schema.ENV_STEPS: v.env_steps[0], "updates": v.updates[0], schema.TRAIN_SECONDS: v.train_seconds[0]}


def optimal_text(v: VariantStats) -> str:
    k, known = v.optimal
    if known == 0:
        return "not logged"
    text = f"{k}/{known}"
    if known < v.n:
        text += f" ({v.n - known} not logged)"
    return text


def representative_run(runs: pd.DataFrame) -> str | None:
    """The median run: runs ranked by episodes to convergence (censored last, then by seed); the middle one."""
    if runs.empty:
        return None
    order = runs.assign(_c=(runs["outcome"] != OUTCOME_CONVERGED).astype(int),
                        _e=runs["episodes"].fillna(np.inf),
                        _s=pd.to_numeric(runs["seed"], errors="coerce").fillna(np.inf))
    order = order.sort_values(["_c", "_e", "_s"])
    return str(order["run_id"].iloc[(len(order) - 1) // 2])


def stop_episodes(runs: pd.DataFrame) -> dict[str, float]:
    """run_id -> the episode each run stopped training at for the report's criterion: its episodes to convergence
    (converged), its cap (censored); runs of unknown outcome are left out (`qpp.report.figures.still_training`)."""
    stop = runs["episodes"].where(runs["outcome"] == OUTCOME_CONVERGED, runs["censor_at"])
    stop = pd.to_numeric(stop, errors="coerce")
    return {str(r): float(e) for r, e in zip(runs["run_id"], stop) if pd.notna(e)}


def stats_cells(v: VariantStats) -> list[str]:
    """Mean, SD, max, min of the converged runs (the paper's columns)."""
    s = v.summary
    return [fmt(s.mean), fmt(s.sd), fmt_int(s.max), fmt_int(s.min)]


def seeds_text(runs: pd.DataFrame) -> str:
    """E.g. "seeds 0-49" or "seeds 0, 3, 7"."""
    seeds = sorted(int(s) for s in pd.to_numeric(runs["seed"], errors="coerce").dropna().unique())
    if not seeds:
        return "seeds unknown"
    if seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return "seeds " + ", ".join(map(str, seeds[:12])) + (", ..." if len(seeds) > 12 else "")


def differing_text(runs: pd.DataFrame) -> str:
    """The line listing every config key whose values differ among the runs a section used."""
    keys = differing_keys(runs)
    if not keys:
        return "Config keys whose values differ among the runs used: none."
    return "Config keys whose values differ among the runs used: " + "; ".join(esc(k) for k in keys) + "."


def others_lines(ctx: Context, name: str, presets: Sequence[str] | None = None, what: str = "the table") -> list[str]:
    """A table of the other variants of experiment `name` (runs left out of `what`), or nothing."""
    others = ctx.others(name, presets)
    if others.empty:
        return []
    rows = []
    for label, part in others.groupby("variant_label", sort=True):
        v = variant_stats(ctx, part, str(part["preset"].iloc[0]), f"{name} other {label}")
        rows.append([esc(label), str(v.n), converged_text(v), fmt(v.summary.mean), fmt(v.summary.sd), seeds_text(part)])
    return [f"Other variants in experiment {esc(name)}, kept apart from {what} (another config than the one "
            "used; named by the keys that differ):", "",
            table(["variant", "runs", OUTCOME_CONVERGED, "mean", "SD", "seeds"], rows,
                  ["l", "r", "l", "r", "r", "l"]), ""]
