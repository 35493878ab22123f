"""The Ablations section's last part, "Each switch's effect on every map and criterion": every ladder rung's and
leave-one-out member's effect per map and per convergence criterion, with sign flips marked, and its chart.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import pandas as pd

from qpp.report import figures, stats
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, fmt_ci, table
from qpp.report.paper import ABLATION_LADDER, ABLATION_LOO, LADDER, LOO, LOO_FULL
from qpp.report.runs import OUTCOME_CONVERGED
from qpp.report.summary import VariantStats, variant_stats, with_criterion

__all__ = ["ablation_effects"]

EFFECT_CRITERIA = ("length", "identical")
"""Criteria the effects table compares (optimal is an oracle score, not a learning criterion)."""


def _effect_of(ctx: Context, v: VariantStats, ref: VariantStats, label: str) -> tuple[float, tuple[float, float]]:
    if not v.summary.converged or not ref.summary.converged:
        return math.nan, (math.nan, math.nan)
    ci = stats.bootstrap_diff_ci(v.values, ref.values, ctx.n_boot, ctx.rng("effects", label, v.preset, ref.preset))
    return v.summary.mean - ref.summary.mean, ci


def _sign(effect: float, ci: tuple[float, float]) -> int:
    """+1 / -1 when the 95% interval excludes 0 on that side, 0 when it covers 0 or is unknown."""
    if not math.isfinite(effect) or not all(math.isfinite(c) for c in ci):
        return 0
    return 1 if ci[0] > 0 else (-1 if ci[1] < 0 else 0)


def ablation_effects(ctx: Context, maps: Sequence[str]) -> Section:
    """Every ladder rung's and leave-one-out member's effect per map and criterion, with sign flips marked.

    A flip between maps (or criteria) is marked when the point estimates have opposite signs; it is
    *significant* when both 95% intervals exclude 0, on opposite sides.
    """
    records = []
    for name, members, kind in ((ABLATION_LADDER, LADDER, "ladder (rung − parent)"),
                                (ABLATION_LOO, LOO, "leave-one-out (member − full)")):
        exp = ctx.experiment(name)
        for m in maps:
            for c in EFFECT_CRITERIA:
                runs = with_criterion(exp[exp["map"] == m], c)
                if runs.empty:
                    continue
                per = {r.preset: variant_stats(ctx, runs[runs["preset"] == r.preset], r.preset, f"effects/{m}/{c}")
                       for r in members if (runs["preset"] == r.preset).any()}
                for r in members:
                    ref_key = r.parent if name == ABLATION_LADDER else (LOO_FULL if r.preset != LOO_FULL else None)
                    if ref_key is None or r.preset not in per or ref_key not in per:
                        continue
                    effect, ci = _effect_of(ctx, per[r.preset], per[ref_key], f"{name}/{m}/{c}")
                    records.append({"ablation": kind, "member": r.preset, "label": r.label, "map": m, "criterion": c,
                                    "effect": effect, "ci_lo": ci[0], "ci_hi": ci[1],
                                    OUTCOME_CONVERGED: f"{per[r.preset].summary.converged}/{per[r.preset].n}",
                                    "sign": _sign(effect, ci)})
    frame = pd.DataFrame(records)
    title = "Each switch's effect on every map and criterion"
    md = [f"### {title}", ""]
    if frame.empty:
        md += ["No ablation member has converged runs on both sides of a comparison.", ""]
        return Section("effects", title, "\n".join(md), status="partial")
    cols = [(m, c) for m in maps for c in EFFECT_CRITERIA if ((frame["map"] == m) & (frame["criterion"] == c)).any()]
    rows = []
    for (kind, label), part in frame.groupby(["ablation", "label"], sort=False):
        cells, signs, points = [], {}, {}
        for m, c in cols:
            hit = part[(part["map"] == m) & (part["criterion"] == c)]
            if hit.empty:
                cells.append("–")
                continue
            r = hit.iloc[0]
            signs[(m, c)] = r["sign"]
            points[(m, c)] = r["effect"]
            cells.append(f"{fmt(r['effect'])} {fmt_ci((r['ci_lo'], r['ci_hi']))}" if math.isfinite(r["effect"])
                         else "–")
        flips = []
        for axis, pairs in (("maps", [((m1, c), (m2, c)) for c in EFFECT_CRITERIA for i, m1 in enumerate(maps)
                                      for m2 in maps[i + 1:]]),
                            ("criteria", [((m, c1), (m, c2)) for m in maps for i, c1 in enumerate(EFFECT_CRITERIA)
                                          for c2 in EFFECT_CRITERIA[i + 1:]])):
            for a, b in pairs:
                if a in points and b in points and math.isfinite(points[a]) and math.isfinite(points[b]) \
                        and points[a] * points[b] < 0:
                    strong = signs.get(a, 0) * signs.get(b, 0) < 0
                    flips.append(f"{'**significant** ' if strong else ''}flip between {axis} "
                                 f"({esc(a[0] if axis == 'maps' else a[1])} vs {esc(b[0] if axis == 'maps' else b[1])})")
        rows.append([esc(kind), esc(label), *cells, "; ".join(dict.fromkeys(flips)) or "–"])
    header = ["ablation", "member", *[f"{esc(m)}, {c}" for m, c in cols], "sign flips"]
    md += ["Δ mean episodes to convergence with its bootstrap 95% interval, per map and criterion (negative: the "
           "switch saves episodes in the ladder; positive: removing it costs episodes in leave-one-out). A flip: "
           "the point estimates have opposite signs; **significant**: both intervals exclude 0 on opposite sides.",
           "", table(header, rows, ["l", "l", *["r"] * len(cols), "l"]), ""]
    n_sig = sum("significant" in r[-1] for r in rows)
    md += [f"{sum(r[-1] != '–' for r in rows)} of {len(rows)} members change sign between maps or criteria; "
           f"{n_sig} of them significantly.", ""]
    figs = {"ablation_effects.png": figures.effects(frame, "Switch effects per map and criterion")}
    md += ["![Switch effects per map and criterion](figures/ablation_effects.png)", ""]
    return Section("effects", title, "\n".join(md), figures=figs, tables={"ablation_effects": frame})

