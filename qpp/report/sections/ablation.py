"""Section "Ablations": the ladder (each switch added one at a time) and leave-one-out (each switch removed
from dyna_sspfq) per map, with each member's own effect, the chart per map, and the effects table
(`qpp.report.sections.effects`).
"""

from __future__ import annotations

import math

import pandas as pd

from qpp.report import figures, stats
from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, fmt_ci, fmt_p, slug, table
from qpp.report.paper import ABLATION_LADDER, ABLATION_LOO, LADDER, LOO, LOO_FULL, Rung
from qpp.report.runs import OUTCOME_CONVERGED, metric_column
from qpp.report.sections.effects import ablation_effects
from qpp.report.summary import (COST_HEADERS, VariantStats, converged_text, cost_cells, cost_record, differing_text,
                                others_lines, seeds_text, variant_stats)
from qpp.report.variants import mixed_reason
from qpp.tracking import schema

__all__ = ["ablation_section"]


def _member_rows(ctx: Context, runs: pd.DataFrame, members: tuple[Rung, ...], label: str):
    """Stats of each known member found, plus unknown presets of the experiment at the end."""
    known = {r.preset for r in members}
    found = [r for r in members if (runs["preset"] == r.preset).any()]
    extra = [Rung(p, p, "(not a known member)") for p in sorted(set(runs["preset"]) - known)]
    missing = [r for r in members if not (runs["preset"] == r.preset).any()]
    per = {r.preset: variant_stats(ctx, runs[runs["preset"] == r.preset], r.preset, label) for r in found + extra}
    return found + extra, missing, per


CENSORED_MARK = "†"
CENSORED_NOTE = (f"{CENSORED_MARK} The member or its reference has censored runs: the effect compares converged runs "
                 "only, so it understates how much slower the more-censored side is.")


SUBTARGET_NOTE = ("Runs with sub-targets: runs in which at least one state reached value_th (Eq. 2) at some episode "
                  "(metric n_subtargets > 0). T and PT act only in those runs: where none is found, switching "
                  "them on changes nothing.")


def _with_subtargets(v: VariantStats) -> str:
    """How many of the variant's runs ever had a sub-target ('–' for an older schema without the metric)."""
    col = v.runs.get(metric_column(schema.N_SUBTARGETS))
    if col is None or col.isna().all():
        return "–"
    return f"{int((col.fillna(0) > 0).sum())}/{v.n}"


def _effect_text(delta: float, v: VariantStats, ref: VariantStats | None) -> str:
    text = fmt(delta)
    if ref is not None and math.isfinite(delta) and (v.summary.censored or ref.summary.censored):
        text += f" {CENSORED_MARK}"
    return text


def _effect(ctx: Context, v: VariantStats, ref: VariantStats | None, label: str) -> tuple[float, tuple, float]:
    if ref is None or not v.summary.converged or not ref.summary.converged:
        return math.nan, (math.nan, math.nan), math.nan
    delta = v.summary.mean - ref.summary.mean
    ci = stats.bootstrap_diff_ci(v.values, ref.values, ctx.n_boot, ctx.rng(label, v.preset, ref.preset, "diff"))
    _, p = stats.mann_whitney(v.values, ref.values)
    return delta, ci, p


def _chart_rows(members: list[Rung], per: dict[str, VariantStats]) -> pd.DataFrame:
    return pd.DataFrame([{
        "label": r.label, "values": per[r.preset].values, "mean": per[r.preset].summary.mean,
        "ci_lo": per[r.preset].summary.ci[0], "ci_hi": per[r.preset].summary.ci[1],
        "count": f"{per[r.preset].summary.converged}/{per[r.preset].n}",
        "censored_at": [c for c in pd.to_numeric(per[r.preset].runs["censor_at"], errors="coerce").dropna()],
    } for r in members])


def _member_cells(r: Rung, v: VariantStats) -> list[str]:
    """A ladder or leave-one-out member's first table cells: label, switches, runs, converged, mean, SD, median, CI."""
    return [esc(r.label), esc(r.switches), str(v.n), converged_text(v), fmt(v.summary.mean), fmt(v.summary.sd),
            fmt(v.summary.median, 1), fmt_ci(v.summary.ci)]


def _member_record(v: VariantStats, delta: float, ci: tuple[float, float], p: float) -> dict:
    """A member's numbers at full precision (the CSV's columns after its name): its statistics and its effect."""
    return {"runs": v.n, OUTCOME_CONVERGED: v.summary.converged, "censored": v.summary.censored, "mean": v.summary.mean,
            "sd": v.summary.sd, "median": v.summary.median, "ci_lo": v.summary.ci[0], "ci_hi": v.summary.ci[1],
            "effect": delta, "effect_ci_lo": ci[0], "effect_ci_hi": ci[1], "p": p, **cost_record(v)}


def _ladder(ctx: Context, runs: pd.DataFrame, where: str, heading: str
            ) -> tuple[list[str], pd.DataFrame | None, pd.DataFrame | None, str]:
    members, missing, per = _member_rows(ctx, runs, LADDER, f"{ABLATION_LADDER}{where}")
    header = ["rung", "switches", "runs", OUTCOME_CONVERGED, "mean", "SD", "median", "95% CI of mean", "vs",
              "own effect (Δ mean)", "95% CI of Δ", "p (vs parent)", "runs with sub-targets", *COST_HEADERS]
    rows, records = [], []
    for r in members:
        v = per[r.preset]
        ref = per.get(r.parent) if r.parent else None
        delta, ci, p = _effect(ctx, v, ref, f"{ABLATION_LADDER}{where}")
        parent = next((x.label for x in LADDER if x.preset == r.parent), "–") if r.parent else "–"
        if r.parent and ref is None:
            parent += " (not run)"
        rows.append([*_member_cells(r, v), esc(parent), _effect_text(delta, v, ref), fmt_ci(ci), fmt_p(p),
                     _with_subtargets(v), *cost_cells(v)])
        records.append({"preset": r.preset, "parent": r.parent, **_member_record(v, delta, ci, p)})
    md = [heading, "",
          f"Experiment {esc(ABLATION_LADDER)} ({esc(_map_text(runs))}, {seeds_text(runs)}): the paper's switches added one at a time. "
          "A rung's own effect is its mean minus its parent's (the rung it adds one switch to; B is a side "
          "branch off L, and C builds on L); negative means the switch saves episodes. Means over converged "
          "runs; intervals are percentile bootstraps; p is the two-sided Mann-Whitney U against the parent.", "",
          table(header, rows, ["l", "l", "r", "l"] + ["r"] * 4 + ["l", "r", "r", "r", "r"] + ["r"] * 3), "",
          SUBTARGET_NOTE, ""]
    if any(CENSORED_MARK in row[9] for row in rows):
        md += [CENSORED_NOTE, ""]
    if missing:
        md += ["Rungs not run: " + ", ".join(esc(r.preset) for r in missing) + ".", ""]
    md += [differing_text(runs), ""]
    return md, _chart_rows(members, per), pd.DataFrame(records), "ok" if not missing else "partial"


def _loo(ctx: Context, runs: pd.DataFrame, where: str, heading: str
         ) -> tuple[list[str], pd.DataFrame | None, pd.DataFrame | None, str]:
    members, missing, per = _member_rows(ctx, runs, LOO, f"{ABLATION_LOO}{where}")
    full = per.get(LOO_FULL)
    header = ["member", "removed", "runs", OUTCOME_CONVERGED, "mean", "SD", "median", "95% CI of mean",
              "effect of removing (member − full)", "95% CI", "p (vs full)", "runs with sub-targets", *COST_HEADERS]
    rows, records = [], []
    for r in members:
        v = per[r.preset]
        ref = full if r.preset != LOO_FULL else None
        delta, ci, p = _effect(ctx, v, ref, f"{ABLATION_LOO}{where}")
        rows.append([*_member_cells(r, v), _effect_text(delta, v, ref), fmt_ci(ci), fmt_p(p), _with_subtargets(v),
                     *cost_cells(v)])
        records.append({"preset": r.preset, **_member_record(v, delta, ci, p)})
    md = [heading, "",
          f"Experiment {esc(ABLATION_LOO)} ({esc(_map_text(runs))}, {seeds_text(runs)}): dyna\\_sspfq with one switch removed each. A "
          "switch's effect is the member's mean minus the full algorithm's; positive means removing it costs "
          "episodes (the switch helps).", "",
          table(header, rows, ["l", "l", "r", "l"] + ["r"] * 11), "", SUBTARGET_NOTE, ""]
    if any(CENSORED_MARK in row[8] for row in rows):
        md += [CENSORED_NOTE, ""]
    if full is None:
        md += ["The full algorithm (loo\\_full) was not run, so no effect can be measured.", ""]
    if missing:
        md += ["Members not run: " + ", ".join(esc(r.preset) for r in missing) + ".", ""]
    md += [differing_text(runs), ""]
    return md, _chart_rows(members, per), pd.DataFrame(records), "ok" if not missing else "partial"


def _map_text(runs: pd.DataFrame) -> str:
    maps = sorted(set(runs["map"]))
    return ", ".join(maps) if maps else "no map"


def _ablation_maps(ctx: Context) -> list[str]:
    """The maps of the two ablation experiments, env1 (the paper's) first."""
    used = ctx.used
    maps = set(used.loc[used["experiment"].isin([ABLATION_LADDER, ABLATION_LOO]), "map"])
    return sorted(maps, key=lambda m: (m != "env1", m))


def ablation_section(ctx: Context, cmp: Comparison) -> Section:
    """The ladder and leave-one-out tables (each switch's own effect) per map, the chart, and the effects table
    (`cmp` declares the two experiments; their members are `LADDER` and `LOO`)."""
    title = "Ablations"
    skipped = ctx.unselected("ablation", title, cmp.experiments)
    if skipped is not None:
        return skipped
    md = [f"## {title}", ""]
    figs, tabs, statuses = {}, {}, set()
    refusals: list[str] = []
    maps = _ablation_maps(ctx)
    for kind, fn, name, heading in (("ladder", _ladder, ABLATION_LADDER, "### Ablation ladder"),
                                    ("loo", _loo, ABLATION_LOO, "### Leave-one-out")):
        gate = ctx.gate(kind, heading[4:], [name], heading="###")
        if gate is not None:
            md.append(gate.markdown)
            statuses.add(gate.status)
    charts: dict[str, tuple] = {}
    for i, m in enumerate(maps):
        where = "" if i == 0 else f"/{m}"
        suffix = "" if i == 0 else f" on {m}"
        parts = []
        for kind, fn, name, heading in (("ladder", _ladder, ABLATION_LADDER, "### Ablation ladder"),
                                        ("loo", _loo, ABLATION_LOO, "### Leave-one-out")):
            runs = ctx.experiment(name)
            runs = runs[runs["map"] == m]
            if runs.empty:
                parts.append(None)
                continue
            members = LADDER if kind == "ladder" else LOO
            presets = [r.preset for r in members] + sorted(set(runs["preset"]) - {r.preset for r in members})
            line = ctx.refusal(name, presets) or mixed_reason(runs, presets, name)
            if line is not None:  # its members' runs mix configs: one line, no numbers
                refused = ctx.refused(kind, heading[4:] + suffix, line, heading="###")
                md.append(refused.markdown)
                refusals.append(refused.refusal)
                statuses.add("refused")
                parts.append(None)
                continue
            text, chart, tab, status = fn(ctx, runs, where, heading + suffix)
            md += text
            statuses.add(status)
            parts.append(chart)
            if tab is not None:
                tabs[f"{name}{'' if i == 0 else '_' + slug(m)}"] = tab
        charts[m] = tuple(parts)
    for i, (m, (ladder_chart, loo_chart)) in enumerate(charts.items()):
        if ladder_chart is None and loo_chart is None:
            continue
        fname = "ablation.png" if i == 0 else f"ablation_{slug(m)}.png"
        figs[fname] = figures.ablation(ladder_chart, loo_chart)
        md += [f"![Ablation on {esc(m)}: episodes to convergence per ladder rung and leave-one-out member]"
               f"(figures/{fname})", "", f"Ablation chart ({esc(m)}): grey dots are converged runs; the marker and "
               "bar are the mean and its 95% bootstrap interval; (converged/total) under each label.", ""]
    for name, what in ((ABLATION_LADDER, "the ladder"), (ABLATION_LOO, "leave-one-out")):
        md += others_lines(ctx, name, what=what)
    if len(maps):
        eff = ablation_effects(ctx, maps)
        md += eff.markdown.splitlines()
        figs.update(eff.figures)
        tabs.update(eff.tables)
    status = "ok" if statuses == {"ok"} else ("not run" if statuses <= {"not run", "not selected"} else "partial")
    if "refused" in statuses:
        status = "refused"
    return Section("ablation", title, "\n".join(md), figures=figs, tables=tabs, status=status,
                   refusal="; ".join(refusals) or None)

