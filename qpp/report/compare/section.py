"""The engine's own rendering of a comparison: a table per map (and per map family), the across-maps part, and the
declared figures; `extras` adds the declared figures and the across-maps part to a section drawn by a renderer
of its own.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import pandas as pd

from qpp.report import figures
from qpp.report.compare import across as across_mod
from qpp.report.compare.declare import Comparison
from qpp.report.compare.select import DEFAULT_BASELINE, baseline_of, comparison_runs
from qpp.report.compare.table import COLUMNS, Row, group_rows
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, fmt_ci, slug, table
from qpp.report.runs import OUTCOME_CONVERGED
from qpp.report.summary import seeds_text, stop_episodes
from qpp.tracking import schema

__all__ = ["CENSORING", "FIGURES", "comparison_section", "extras"]

CENSORING = ("Censored runs (not converged by their cap) are counted in *converged* and shown at their cap; means, "
             "SDs, medians, the interval of the mean and the ratio of means are over converged runs only. The "
             "Mann-Whitney p and P(fewer episodes than baseline) use every run: a censored run ranks above (needs "
             "more episodes than) every converged run and ties with the other censored runs.")


def _controls(ctx: Context, cmp: Comparison) -> dict[str, pd.DataFrame]:
    out = {}
    for c in cmp.controls:
        name = str(c.get("variant") or "")
        source = cmp if not c.get("experiment") else Comparison(key=cmp.key, title="", experiments=(c["experiment"],))
        runs = comparison_runs(ctx.used, source, ctx.conf_dir, controls=True)
        runs = runs[(runs["label"] == name) | (runs["preset"] == name)]
        out[str(c.get("label") or f"control: {name}")] = runs
    return out


def _table(rows: Sequence[Row], columns: Sequence[str]) -> str:
    cols = [COLUMNS[c] for c in columns if c in COLUMNS]
    body = [[esc(r.label) + (" (baseline)" if r.baseline else ""), *[c.cell(r) for c in cols]] for r in rows]
    return table(["variant", *[c.header for c in cols]], body, ["l", *["r"] * len(cols)])


def _ranking(rows: Sequence[Row]) -> list[str]:
    """The ranking within each information class, when the group's methods are of more than one class."""
    from qpp.report.compare.ranking import Ranked, mixed_classes, ranking_table

    ranked = [Ranked(r.label, r.information, r.v, r.control) for r in rows]
    return ranking_table(ranked) if mixed_classes(ranked) else []


def _records(grouping: str, rows: Sequence[Row], columns: Sequence[str]) -> list[dict]:
    out = []
    for r in rows:
        rec = {"grouping": grouping, "group": r.group, "label": r.label, "baseline": r.baseline, "control": r.control}
        for c in columns:
            if c in COLUMNS:
                rec.update(COLUMNS[c].record(r))
        out.append(rec)
    return out


def _groupings(cmp: Comparison, runs: pd.DataFrame) -> list[tuple[str, str]]:
    """(grouping, column) of the per-group tables: per map (column task), per map family where it adds one."""
    out = []
    if "map" in cmp.group:
        out.append(("map", "task"))
    families = runs.groupby("problem")["task"].nunique()
    if "map_family" in cmp.group and (runs["problem"] != runs["task"]).any() and (families > 1).any():
        out.append(("map family", "problem"))
    return out or [("all runs", "problem")]


MAX_PANELS = 12
"""Panels of a facetted figure: its groups are the maps while there are at most this many, else the problems."""


def _figure_groups(runs: pd.DataFrame, by: str) -> str:
    """The column a comparison's figures are facetted by: `by`, or the problems when `by` has too many groups."""
    return by if runs[by].nunique() <= MAX_PANELS else "problem"


def _episodes(ctx: Context, cmp: Comparison, groups: dict[str, pd.DataFrame], order: list[str]):
    name = f"{slug(cmp.key)}_episodes.png"
    fig = figures.episodes_panels(groups, order, f"{cmp.title}: episodes to convergence per run")
    return {name: fig}, [f"![{esc(cmp.title)}: episodes to convergence per run](figures/{name})", "",
                         "One point per run over a box of the converged runs (quartiles, min-max); crosses: censored "
                         "runs at their cap; under each variant, converged/runs.", ""]


def _curves(ctx: Context, cmp: Comparison, groups: dict[str, pd.DataFrame], order: list[str]):
    if ctx.store is None:
        return {}, []
    key = schema.TRAIN_PREFIX + schema.STEPS
    curves = {g: {str(label): ctx.store.many(p["run_id"], key) for label, p in part.groupby("label")}
              for g, part in groups.items()}
    if not any(s for c in curves.values() for s in c.values()):
        return {}, []
    stops = {k: v for part in groups.values() for k, v in stop_episodes(part).items()}
    name = f"{slug(cmp.key)}_curves.png"
    fig = figures.curves_panels(curves, stops, order, f"{cmp.title}: steps per episode until convergence")
    return {name: fig}, [f"![{esc(cmp.title)}: steps per episode](figures/{name})", "",
                         "Steps per episode: the mean over the runs not yet converged (95% band), cut where fewer "
                         "than 5 remain; dotted, right axis: how many runs have not yet converged (a run counts up "
                         "to its convergence episode, a censored one up to its cap).", ""]


def _pareto(ctx: Context, cmp: Comparison, groups: dict[str, pd.DataFrame], order: list[str]):
    """One Pareto figure per map family (problem): episodes against all Q updates, classes marked; the text names
    the front and the best method on each axis within each class."""
    from qpp.report.compare.pareto import best_text, cost_points, pareto_front
    from qpp.report.compare.table import information_of

    runs = pd.concat(list(groups.values()))
    controls = _controls(ctx, cmp)
    figs, md = {}, []
    for problem, part in runs.groupby("problem", sort=True):
        mine = {name: c[c["problem"].astype(str) == str(problem)] for name, c in controls.items()}
        info = {str(label): information_of(p) for label, p in part.groupby("label")}
        info.update({name: information_of(c) for name, c in mine.items() if len(c)})
        points = cost_points(part, info, mine)
        fronts = pareto_front(points)
        name = f"{slug(cmp.key)}_pareto_{slug(str(problem))}.png"
        if len(figures.drawable(points)):
            figs[name] = figures.pareto_figure(points, fronts, f"{cmp.title}, {problem}: episodes against Q updates")
            md += [f"![{esc(cmp.title)}, {esc(str(problem))}: episodes against Q updates](figures/{name})", ""]
        best = best_text(points)
        md += [f"**Cost axes, {esc(str(problem))}** (means per run; episodes over converged runs, the costs over "
               "every run; marker and colour: information class, hollow: controls): "
               + (f"{best}. " if best else "")
               + ("Pareto front within each class (no method of the class needs both fewer episodes and fewer "
                  "updates): " + "; ".join(f"{esc(c) or '–'}: {', '.join(esc(f) for f in labels)}"
                                           for c, labels in fronts.items()) + "."
                  if fronts else "No method converged: no front, and no figure."), ""]
    return figs, md


FIGURES: dict[str, Callable[..., tuple[dict, list[str]]]] = {"episodes": _episodes, "curves": _curves,
                                                              "pareto": _pareto}
"""The engine's figures a comparison can declare: name -> fn(ctx, cmp, groups, order) -> (figures, markdown)."""


def _figures(ctx: Context, cmp: Comparison, runs: pd.DataFrame, by: str, order: list[str]) -> tuple[dict, list[str]]:
    figs, md = {}, []
    groups = {str(g): part for g, part in runs.groupby(_figure_groups(runs, by), sort=True)}
    for kind in cmp.figures:
        if groups:
            more, lines = FIGURES[kind](ctx, cmp, groups, order)
            figs.update(more)
            md += lines
    return figs, md


def _across(ctx: Context, cmp: Comparison, runs: pd.DataFrame, baseline: str | None) -> tuple[list[str], dict, dict]:
    if "across" not in cmp.group or baseline is None or runs["problem"].nunique() < 2:
        return [], {}, {}
    res = across_mod.across(runs, baseline, ctx.n_boot, ctx.seed, f"{cmp.key}/across")
    md = ["### Across maps", "",
          f"{len(res.problems)} problems (map family and move set), runs pooled over seeds and scenarios, computed "
          f"with rliable: each run's score is its speed-up over {esc(baseline)}'s median on the same problem (the "
          "median's episodes over the run's own; 1 = as fast as the baseline's typical run). **Censored runs score "
          "0**: worse than every converged run, tied with each other. IQM: the mean of the middle half of all runs' "
          f"scores, its 95% interval a stratified bootstrap ({res.reps} resamples of the runs within each problem); "
          f"P(improvement): the chance that a run of the variant needs fewer episodes than one of {esc(baseline)} "
          "on the same problem, averaged over the problems both ran; performance profiles: the fraction of runs "
          f"whose speed-up exceeds each threshold ({res.profile_reps} resamples for the bands).", ""]
    if res.dropped:
        md += [f"Left out (no converged {esc(baseline)} run, so no scale): {esc(', '.join(res.dropped))}.", ""]
    rows = [[esc(r["label"]), str(r["problems"]), f"{r['runs'] - r['censored']}/{r['runs']}", fmt(r["iqm"], 3),
             fmt_ci((r["iqm_ci_lo"], r["iqm_ci_hi"]), 3),
             "baseline" if r["label"] == baseline else fmt(r["p_improvement"], 3)] for r in res.rows]
    md += [table(["variant", "problems", OUTCOME_CONVERGED, "IQM speed-up", "95% CI", "P(improvement)"], rows,
                 ["l", "r", "r", "r", "r", "r"]), ""]
    name = f"{slug(cmp.key)}_across.png"
    fig = figures.across_figure(res, f"{cmp.title}: across {len(res.problems)} problems, against {baseline}")
    md += [f"![{esc(cmp.title)}: across maps](figures/{name})", ""]
    return md, {name: fig}, {f"{cmp.key}_across": pd.DataFrame(res.rows)}


HEADLINE_PARTS = 4
"""Variant-and-map pairs a comparison's headline names (the rest: "and N more")."""


def _headline(cmp: Comparison, per: dict[str, list[Row]], baseline: str | None) -> str:
    """One line: each variant's ratio of means to the baseline's per group, its interval and P(improvement)."""
    parts = []
    for group, rows in per.items():
        for r in rows:
            if r.baseline or r.control or not math.isfinite(r.ratio):
                continue
            parts.append(f"{esc(r.label)} needs {r.ratio:.2f}x the episodes of {esc(baseline)} on {esc(group)} "
                         f"(95% CI {fmt_ci(r.ratio_ci)}; P(fewer episodes) {fmt(r.p_improvement)}; "
                         f"{r.v.summary.converged}/{r.v.n} converged)")
    if not parts:
        return f"{esc(cmp.title)}: no variant with converged runs to set beside {esc(baseline or 'a baseline')}."
    more = len(parts) - HEADLINE_PARTS
    return (f"{esc(cmp.title)}: " + "; ".join(parts[:HEADLINE_PARTS])
            + (f"; and {more} more (see its section)" if more > 0 else "") + ".")


def extras(ctx: Context, cmp: Comparison, section: Section) -> Section:
    """`section` (a renderer's) with the comparison's declared figures and across-maps part appended."""
    if section.status not in ("ok", "partial") or not (cmp.figures or "across" in cmp.group):
        return section
    runs = comparison_runs(ctx.used, cmp, ctx.conf_dir)
    if runs.empty:
        return section
    baseline = baseline_of(runs, cmp.baseline, ctx.baseline)
    order = sorted(runs["label"].unique(), key=lambda x: (x != baseline, x))
    figs, md = _figures(ctx, cmp, runs, _groupings(cmp, runs)[0][1], order)
    more, across_figs, tabs = _across(ctx, cmp, runs, baseline)
    section.markdown = "\n".join([section.markdown.rstrip("\n"), "", *md, *more])
    section.figures.update({**figs, **across_figs})
    section.tables.update(tabs)
    return section


def comparison_section(ctx: Context, cmp: Comparison) -> Section:
    """The engine's rendering of `cmp`: per group a table of every variant against the baseline, the figures,
    and the across-maps part."""
    gate = ctx.gate(cmp.key, cmp.title, list(cmp.experiments))
    if gate is not None:
        return gate
    runs = comparison_runs(ctx.used, cmp, ctx.conf_dir)
    md = [f"## {esc(cmp.title)}", ""]
    if runs.empty:
        md += [f"No used run of {esc(', '.join(cmp.experiments))} passes the comparison's filters.", ""]
        return Section(cmp.key, cmp.title, "\n".join(md), status="partial")
    baseline = baseline_of(runs, cmp.baseline, ctx.baseline)
    found = runs["label"].value_counts().sort_index()
    of_q = baseline is not None and (runs.loc[runs["label"] == baseline, "preset"] == DEFAULT_BASELINE).all()
    how = ("declared" if cmp.baseline else "report.baseline" if ctx.baseline else
           "q, present" if of_q else "the variant with most runs, as there is no q")
    md += [f"Experiment{'s' if len(cmp.experiments) > 1 else ''} {esc(', '.join(cmp.experiments))} "
           f"({seeds_text(runs)}): " + ", ".join(f"{esc(k)} ({n} runs)" for k, n in found.items()) + ". "
           + (f"Baseline: **{esc(baseline)}** ({how}; `report.baseline=LABEL` chooses another)." if baseline else
              f"Baseline {esc(cmp.baseline or ctx.baseline)} has no runs here: choose report.baseline from the "
              "variants listed."), "", CENSORING, ""]
    records, first = [], None
    controls = _controls(ctx, cmp)
    groupings = _groupings(cmp, runs)
    for grouping, by in groupings:
        per = group_rows(ctx, runs, by, baseline, f"{cmp.key}/{grouping}", cmp.criterion, controls)
        first = per if first is None else first
        for group, rows in per.items():
            md += [f"**{esc(group)}** ({grouping}; {seeds_text(runs[runs[by] == group])}):", "",
                   _table(rows, cmp.columns), "", *_ranking(rows)]
            records += _records(grouping, rows, cmp.columns)
    order = sorted(runs["label"].unique(), key=lambda x: (x != baseline, x))
    figs, fig_md = _figures(ctx, cmp, runs, groupings[0][1], order)
    more, across_figs, tabs = _across(ctx, cmp, runs, baseline)
    md += fig_md + more
    return Section(cmp.key, cmp.title, "\n".join(md), figures={**figs, **across_figs},
                   tables={cmp.key: pd.DataFrame(records), **tabs}, status="ok" if baseline else "partial",
                   headline=_headline(cmp, first or {}, baseline))
