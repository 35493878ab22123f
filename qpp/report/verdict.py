"""Does a paper table's claim reproduce: the verdict on two variants' episodes to convergence, in plain words."""

from __future__ import annotations

import math

from qpp.report.md import esc, fmt_int, fmt_p
from qpp.paper import PAPER_RUNS, TableSpec
from qpp.report.summary import VariantStats

__all__ = ["ALPHA", "verdict"]

ALPHA = 0.05
"""Significance level of the verdicts' direction."""


def _all_censored(v: VariantStats) -> bool:
    return v.n > 0 and v.summary.censored == v.n and len(v.censor_at) == 1


def verdict(spec: TableSpec, base: VariantStats, imp: VariantStats, p: float,
            ratio_ci: tuple[float, float], p_censored: float = math.nan) -> tuple[str, str]:
    """(the verdict line, a short form for the headline): does the paper's claim reproduce, in plain words.

    Direction: which variant needs fewer episodes (means of converged runs), significant when the two-sided
    Mann-Whitney p < 0.05. Size: reproduces when the paper's ratio of means lies in our bootstrap 95%
    interval of the ratio improved / baseline. When every run of one variant is censored (and the other has
    converged runs), the direction is judged by the test with censored runs ranked last (`p_censored`) and
    the ratio is bounded by the cap.
    """
    paper = spec.paper_ratio
    one_sided = None
    if base.summary.converged == 0 or imp.summary.converged == 0:
        if imp.summary.converged and _all_censored(base):
            one_sided = ("below", imp.summary.mean / base.censor_at[0])
        elif base.summary.converged and _all_censored(imp):
            one_sided = ("above", imp.censor_at[0] / base.summary.mean)
        else:
            absent = [v.preset for v in (imp, base) if v.n == 0]
            if absent:
                return (f"Cannot judge: {esc(' and '.join(absent))} not run in this experiment.",
                        "cannot judge (a variant not run)")
            none = " and ".join(v.preset for v in (imp, base) if v.summary.converged == 0)
            return (f"Cannot judge: no run of {esc(none)} converged, so there is no mean to compare "
                    f"(raise train.max_episodes or check the runs).", "cannot judge (no converged runs)")
    if one_sided is None:
        ratio = imp.summary.mean / base.summary.mean
        faster_first = ratio < 1
        p_text = f"p = {fmt_p(p)}"
        p_used = p
    else:
        ratio = one_sided[1]
        faster_first = one_sided[0] == "below"
        p_used = p_censored
        censored_v = base if faster_first else imp
        p_text = (f"every {esc(censored_v.preset)} run censored at {fmt_int(censored_v.censor_at[0])}; "
                  f"p = {fmt_p(p_censored)} with censored runs ranked last")
    faster, slower = (imp, base) if faster_first else (base, imp)
    if faster_first == (paper < 1):
        if math.isfinite(p_used) and p_used < ALPHA:
            direction = f"Direction reproduces ({esc(faster.preset)} needs fewer episodes, {p_text})"
            short = "direction reproduces"
        else:
            direction = (f"Direction as in the paper ({esc(faster.preset)} needs fewer episodes) but not "
                         f"significant ({p_text})")
            short = "direction not significant"
    else:
        direction = (f"Direction does not reproduce: {esc(faster.preset)} needs fewer episodes than "
                     f"{esc(slower.preset)}, against the paper's claim ({p_text})")
        short = "direction does not reproduce"
    lo, hi = ratio_ci
    if one_sided is not None:
        side, bound = one_sided
        sign = "<" if side == "below" else ">"
        ok = paper < bound if side == "below" else paper > bound
        size = (f"size {'may reproduce' if ok else 'does not'}: ours {sign} {bound:.2f}x (the censored variant "
                f"needs more than its cap) vs the paper's {paper:.2f}x")
        short += ", size " + ("not judged" if ok else "does not")
    elif not (math.isfinite(lo) and math.isfinite(hi)):
        size = (f"size cannot be judged (fewer than 2 converged runs of a variant): ours {ratio:.2f}x vs the "
                f"paper's {paper:.2f}x")
        short += ", size not judged"
    elif lo <= paper <= hi:
        size = f"size reproduces: ours {ratio:.2f}x (95% CI {lo:.2f}-{hi:.2f}) vs the paper's {paper:.2f}x"
        short += ", size reproduces"
    else:
        size = f"size does not: ours {ratio:.2f}x (95% CI {lo:.2f}-{hi:.2f}) vs the paper's {paper:.2f}x"
        short += ", size does not"
    text = f"{direction}; {size}."
    censored = base.summary.censored + imp.summary.censored
    if censored:
        text += (f" Caution: {censored} of {base.n + imp.n} runs {'is' if censored == 1 else 'are'} censored; means "
                 "are over converged runs only, which flatters the variant that censors more.")
    if min(base.n, imp.n) < PAPER_RUNS:
        text += f" Based on {imp.n} and {base.n} runs, against the paper's {PAPER_RUNS} each."
    return text, short

