"""Section "Tuned baselines": Tables 1-3 with each preset beside its tuned twin ``tuned_<preset>`` (experiment
``tuned``; conf/algorithm/tuned_*.yaml written by ``python -m pipelines.tune``), per map (env1, where the tuning ran
on other seeds, and room-32-32-4, held out), and for each table whether its direction (the improved preset needs
fewer episodes than its baseline) survives when both sides are tuned (docs/fair-comparisons.md).
"""

from __future__ import annotations

import math

import pandas as pd

from qpp.paper import PAPER_TABLES
from qpp.report.compare.declare import Comparison
from qpp.report.compare.select import comparison_runs
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, fmt_ci, table
from qpp.report.sections.transplant import Effect, effect, episodes_of

__all__ = ["PAIRS", "TUNED_PREFIX", "direction", "tuned_section"]

TUNED_PREFIX = "tuned_"
"""A tuned preset's name: the prefix and the preset it was tuned from."""

PAIRS = tuple((f"Table {PAPER_TABLES[k].number}", PAPER_TABLES[k].improved, PAPER_TABLES[k].baseline)
              for k in ("table1", "table2", "table3"))
"""(table, improved preset, baseline preset) of Tables 1-3."""

EXTRA = ("dynaq_classic", "prioritized_sweeping")
"""The classical planners tuned beside the paper's presets (rows of their own, in no table's pair)."""


def direction(e: Effect) -> str:
    """'holds' when the improved preset's mean over its baseline's has a 95% interval below 1, 'reversed' above 1,
    'unclear' when the interval holds 1, 'not measured' without one."""
    lo, hi = e.ci
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "not measured"
    return "holds" if hi < 1 else "reversed" if lo > 1 else "unclear"


def _cells(runs: pd.DataFrame) -> list[str]:
    done = episodes_of(runs)
    mean = float(done.mean()) if len(done) else math.nan
    return [f"{len(done)}/{len(runs)}", fmt(mean)]


def tuned_section(ctx: Context, cmp: Comparison) -> Section:
    """Per map: each preset and its tuned twin; per table of 1-3 the direction with default and with tuned configs."""
    name = cmp.experiments[0]
    title = "Tuned baselines: Tables 1-3 with tuned configs"
    gate = ctx.gate(name, title, list(cmp.experiments))
    if gate is not None:
        return gate
    runs = comparison_runs(ctx.used, cmp, ctx.conf_dir)
    presets = [p for _, imp, base in PAIRS for p in (base, imp)] + list(EXTRA)
    presets = list(dict.fromkeys(presets))
    md = [f"## {title}", "",
          f"Experiment {esc(name)}: each preset beside its tuned twin (tuned\\_PRESET: Optuna, the same budget for "
          "every preset, on env1 with seeds other than these), on env1 and on maps no preset was tuned on. Means "
          "over converged runs; ratio: tuned over default, with a bootstrap 95% interval. A table's direction "
          "*holds* when the improved preset's mean over its baseline's has an interval below 1.", ""]
    records, survive = [], []
    for m in sorted(runs["task"].unique()):
        here = runs[runs["task"] == m]
        rows = []
        for p in presets:
            own, twin = here[here["preset"] == p], here[here["preset"] == TUNED_PREFIX + p]
            if own.empty and twin.empty:
                continue
            e = effect(ctx, episodes_of(twin), episodes_of(own), name, m, p, "tuned")
            rows.append([esc(p), *_cells(own), *_cells(twin), f"{fmt(e.ratio, 2)}x {fmt_ci(e.ci, 2)}"])
            records.append({"map": m, "preset": p, "tuned_over_default": e.ratio, "ci_lo": e.ci[0], "ci_hi": e.ci[1],
                            "default_converged": len(episodes_of(own)), "default_runs": len(own),
                            "tuned_converged": len(episodes_of(twin)), "tuned_runs": len(twin)})
        md += [f"**{esc(m)}**:", "",
               table(["preset", "default converged", "default mean", "tuned converged", "tuned mean",
                      "tuned / default"], rows, ["l", "r", "r", "r", "r", "r"]), ""]
        pair_rows = []
        for label, imp, base in PAIRS:
            by = {k: episodes_of(here[here["preset"] == k]) for k in (imp, base, TUNED_PREFIX + imp,
                                                                       TUNED_PREFIX + base)}
            d = effect(ctx, by[imp], by[base], name, m, label, "default")
            t = effect(ctx, by[TUNED_PREFIX + imp], by[TUNED_PREFIX + base], name, m, label, "tuned")
            kept = direction(d) == "holds" and direction(t) == "holds"
            pair_rows.append([label, f"{esc(imp)} / {esc(base)}", f"{fmt(d.ratio, 2)}x {fmt_ci(d.ci, 2)}", direction(d),
                              f"{fmt(t.ratio, 2)}x {fmt_ci(t.ci, 2)}", direction(t),
                              "**yes**" if kept else "no" if direction(d) == "holds" else "–"])
            records.append({"map": m, "table": label, "pair": f"{imp}/{base}", "default_ratio": d.ratio,
                            "default_direction": direction(d), "tuned_ratio": t.ratio,
                            "tuned_direction": direction(t), "survives": kept})
            if kept:
                survive.append(f"{label} on {m}")
        md += [table(["table", "pair", "default ratio", "default direction", "tuned ratio", "tuned direction",
                      "survives tuning"], pair_rows, ["l", "l", "r", "l", "r", "l", "l"]), ""]
    measured = sum(1 for r in records if "survives" in r)
    text = (f"Directions that survive tuning both sides: {', '.join(esc(s) for s in survive) or 'none'} "
            f"(of {measured} table-and-map pairs).")
    md += [f"**Verdict:** {text}", ""]
    return Section(name, title, "\n".join(md), tables={name: pd.DataFrame(records)},
                   headline=f"Tuned baselines: {text}")
