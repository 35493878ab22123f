"""Methods ranked within each information class, never across (docs/readings.md §9): a method told the map's
geometry or a planner's answer is not ranked against one told nothing. Controls are shown beside the ranks and
never ranked.

A method's rank within its class is by its median episodes to convergence over every run, a censored run
counting as more than any converged one (so a method that censors half its runs ranks below every method that
converges more often); ties by the mean over converged runs, then by name.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from qpp.report.md import esc, fmt, table
from qpp.report.runs import OUTCOME_CONVERGED
from qpp.report.summary import VariantStats

__all__ = ["Ranked", "censored_median", "mixed_classes", "rank_within_classes", "ranking_table"]


@dataclass(frozen=True)
class Ranked:
    """One row of a ranking: a method with its rank in its class, or a control (rank None)."""

    label: str
    information: str
    v: VariantStats
    control: bool = False
    rank: int | None = None


def censored_median(v: VariantStats) -> float:
    """The median episodes over every run, censored runs above every converged one (inf when they are the
    middle); NaN without runs of known outcome."""
    values = np.concatenate([np.asarray(v.values, float), np.full(v.summary.censored, np.inf)])
    return float(np.median(values)) if values.size else math.nan


def _key(r: Ranked) -> tuple:
    med = censored_median(r.v)
    mean = r.v.summary.mean if r.v.summary.converged else math.inf
    return (math.inf if math.isnan(med) else med, mean, r.label)


def rank_within_classes(rows: Sequence[Ranked]) -> list[Ranked]:
    """`rows` ranked within each information class (classes by name, methods by rank), controls last, unranked."""
    out = []
    methods = [r for r in rows if not r.control]
    for cls in sorted({r.information for r in methods}):
        mine = sorted((r for r in methods if r.information == cls), key=_key)
        out += [Ranked(r.label, r.information, r.v, False, i + 1) for i, r in enumerate(mine)]
    return out + [Ranked(r.label, r.information, r.v, True, None) for r in rows if r.control]


def mixed_classes(rows: Sequence[Ranked]) -> bool:
    """True when the methods (controls left out) are of more than one information class."""
    return len({r.information for r in rows if not r.control}) > 1


def _median_text(v: VariantStats) -> str:
    med = censored_median(v)
    return "censored" if med == math.inf else fmt(med, 1)


def ranking_table(rows: Sequence[Ranked]) -> list[str]:
    """Markdown lines: the ranking within each class, the controls below it marked as not ranked."""
    body = []
    for r in rank_within_classes(rows):
        body.append([esc(r.information) or "–", "control (not ranked)" if r.control else str(r.rank), esc(r.label),
                     _median_text(r.v), f"{r.v.summary.converged}/{r.v.n}", fmt(r.v.summary.mean)])
    return ["Ranked within each information class (never across; controls shown, not ranked); rank by the median "
            "episodes over every run, censored runs counting as more than any converged one:", "",
            table(["information", "rank", "variant", "median episodes (censored last)", OUTCOME_CONVERGED,
                   "mean episodes (converged)"], body, ["l", "r", "l", "r", "r", "r"]), ""]
