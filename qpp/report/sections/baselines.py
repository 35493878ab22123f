"""Section "Classical baselines": Dyna-Q, prioritized sweeping and Watkins's Q(lambda) beside q and dyna_sspfq,
in the same loop with the same convergence criterion."""

from __future__ import annotations

import math

import pandas as pd

from qpp.report import stats
from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, fmt_ci, fmt_p, table
from qpp.report.paper import BASELINE_ORDER, BASELINES
from qpp.report.runs import OUTCOME_CONVERGED
from qpp.report.summary import (COST_HEADERS, converged_text, cost_cells, cost_record, differing_text, known_text, optimal_text, others_lines, seeds_text,
                                variant_stats)
from qpp.report.variants import mixed_reason

__all__ = ["baselines_section"]


def baselines_section(ctx: Context, cmp: Comparison) -> Section:
    """The classical baselines beside q and dyna_sspfq, same loop and convergence criterion."""
    name = cmp.experiments[0]
    order = tuple(cmp.option("order", BASELINE_ORDER))
    title = "Classical baselines"
    gate = ctx.gate("baselines", title, [name])
    if gate is not None:
        return gate
    runs = ctx.experiment(name)
    presets = [p for p in order if (runs["preset"] == p).any()]
    presets += sorted(set(runs["preset"]) - set(presets))
    refusal = ctx.refusal(name, [*order, *presets]) or mixed_reason(runs, presets, name)
    if refusal is not None:
        return ctx.refused("baselines", title, refusal)
    per = {p: variant_stats(ctx, runs[runs["preset"] == p], p, name) for p in presets}
    ref = per.get("q")
    header = ["preset", "runs", OUTCOME_CONVERGED, "mean", "SD", "median", "95% CI of mean", "p (vs q)", "optimal path",
              "mean path / optimal", *COST_HEADERS, "mean planning updates"]
    rows, records = [], []
    for p in presets:
        v = per[p]
        pval = stats.mann_whitney(v.values, ref.values)[1] if ref is not None and p != "q" else math.nan
        rows.append([esc(p), str(v.n), converged_text(v), fmt(v.summary.mean), fmt(v.summary.sd),
                     fmt(v.summary.median, 1), fmt_ci(v.summary.ci), fmt_p(pval), optimal_text(v),
                     known_text(v.over_optimal, v.n, 3, " reaching the goal"), *cost_cells(v),
                     fmt(v.planning_updates[0], 0)])
        records.append({"preset": p, "runs": v.n, OUTCOME_CONVERGED: v.summary.converged,
                        "censored": v.summary.censored, "mean": v.summary.mean, "sd": v.summary.sd,
                        "median": v.summary.median,
                        "ci_lo": v.summary.ci[0], "ci_hi": v.summary.ci[1], "p_vs_q": pval,
                        **cost_record(v)})
    missing = [p for p in order if p not in per]
    md = [f"## {title}", "",
          f"Experiment {name} (env1, {seeds_text(runs)}): Dyna-Q (Sutton & Barto 8.2), prioritized sweeping "
          "(8.4) and Watkins's Q(lambda) (12.10), which the paper does not compare with, in the same loop with the "
          "same convergence criterion. p: two-sided Mann-Whitney U of the converged runs against q.", "",
          table(header, rows, ["l", "r", "l"] + ["r"] * 11), ""]
    if missing:
        md += ["Not run: " + ", ".join(esc(p) for p in missing) + ".", ""]
    md += [differing_text(runs), "", *others_lines(ctx, name, what="the baselines table")]
    return Section("baselines", title, "\n".join(md), tables={"baselines": pd.DataFrame(records)},
                   status="ok" if not missing else "partial")

