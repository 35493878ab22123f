"""Section "Tables 1-4 under each convergence criterion": every run scores docs/readings.md §2's three criteria (metrics
``episodes_to_convergence_<c>`` and ``converged_<c>``); the tables' means, SDs and ratios under each, beside the
paper's, and which criterion the paper's spread favours.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, table
from qpp.paper import TABLES
from qpp.report.runs import OUTCOME_CONVERGED
from qpp.report.summary import CRITERIA, VariantStats, ratio, table_runs, variant_stats, with_criterion

__all__ = ["criteria_section"]

CRITERION_TEXT = {
    "length": "greedy path reaches the goal with the same length for K episodes (the headline)",
    "identical": "greedy path identical for K episodes",
    "optimal": "greedy path as short as the planner's optimum for K episodes (an oracle score)",
}


def _mean_sd(v: VariantStats) -> str:
    s = v.summary
    if not s.converged:
        return f"– (0/{s.n})"
    text = f"{fmt(s.mean)} ± {fmt(s.sd)}"
    return text if s.converged == s.n else f"{text} ({s.converged}/{s.n})"


def criteria_section(ctx: Context, cmp: Comparison) -> Section:
    """Tables 1-4 with each criterion: mean ± SD of converged runs, converged counts, ratios, beside the paper."""
    specs = [t for t in TABLES if t.key in cmp.experiments]
    title = "Tables 1-4 under each convergence criterion"
    gate = ctx.gate("criteria", title, [t.key for t in specs])
    if gate is not None:
        return gate
    header = ["table", "preset", "paper mean ± SD", *[f"{c}" for c in CRITERIA]]
    rows, ratio_rows, records = [], [], []
    cvs: dict[str, list[float]] = {c: [] for c in CRITERIA}
    for spec in specs:
        runs = table_runs(ctx, spec)
        if runs.empty:
            continue
        per = {c: {p: variant_stats(ctx, with_criterion(runs[runs["preset"] == p], c), p, f"criteria/{spec.key}/{c}")
                   for p in spec.presets} for c in CRITERIA}
        for row in spec.rows:
            cells = [_mean_sd(per[c][row.preset]) for c in CRITERIA]
            rows.append([str(spec.number), esc(row.preset), f"{row.mean:.2f} ± {row.sd:.2f}", *cells])
            for c in CRITERIA:
                s = per[c][row.preset].summary
                records.append({"table": spec.number, "preset": row.preset, "criterion": c, "runs": s.n,
                                OUTCOME_CONVERGED: s.converged, "mean": s.mean, "sd": s.sd, "median": s.median,
                                "ci_lo": s.ci[0], "ci_hi": s.ci[1], "paper_mean": row.mean, "paper_sd": row.sd})
                if s.converged > 1 and s.mean > 0:
                    cvs[c].append((s.sd / s.mean) / (row.sd / row.mean))
        ratios = [ratio(per[c][spec.improved], per[c][spec.baseline]) for c in CRITERIA]
        ratio_rows.append([str(spec.number), f"{esc(spec.improved)} / {esc(spec.baseline)}",
                           f"{spec.paper_ratio:.2f}x", *[fmt(r) + "x" if math.isfinite(r) else "–" for r in ratios]])
    md = [f"## {title}", "",
          "Every run scores all three criteria of docs/readings.md §2 (K = `convergence.patience` episodes in a row): " +
          "; ".join(f"**{c}**: {CRITERION_TEXT[c]}" for c in CRITERIA) + ". Training stops when `length` and "
          "`identical` have both converged, so one run serves every criterion; `optimal` is censored when the "
          "greedy path was not optimal for K episodes by then. Mean ± SD over converged runs (converged/runs "
          "when some are censored).", "",
          table(header, rows, ["r", "l", "r", "r", "r", "r"]), "",
          "Ratios of means (improved / baseline), the quantity the verdicts judge:", "",
          table(["table", "pair", "paper", *CRITERIA], ratio_rows, ["r", "l", "r", "r", "r", "r"]), ""]
    spread = {c: float(np.median(v)) for c, v in cvs.items() if v}
    if spread:
        nearest = min(spread, key=lambda c: abs(math.log(spread[c])))
        md += ["Spread: per row, our coefficient of variation (SD / mean) over the paper's; the median of that "
               "ratio is " + ", ".join(f"{c} {fmt(v)}x" for c, v in spread.items()) + f". The paper's SDs favour "
               f"**{nearest}** (the ratio nearest 1x; our maps are not the paper's, so only the relative spread is "
               "compared).", ""]
    return Section("criteria", title, "\n".join(md), tables={"criteria": pd.DataFrame(records)})

