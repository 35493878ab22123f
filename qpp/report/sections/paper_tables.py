"""Section "Table N" (one per paper table, 1-4): the table beside the paper's, its details, the Mann-Whitney
test, the verdict (`qpp.report.verdict`) and Figure N+1 (Figures 2-5); Table 4 adds its first phase on env1.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import pandas as pd

from qpp.report import figures, stats
from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, fmt_ci, fmt_int, fmt_p, table
from qpp.paper import PAPER_TABLES, TableSpec
from qpp.report.runs import OUTCOME_CONVERGED, tag_column
from qpp.report.summary import (COST_HEADERS, VariantStats, converged_text, cost_cells, differing_text, known_text, optimal_text, others_lines,
                                representative_run, seeds_text, stats_cells, stop_episodes, variant_stats)
from qpp.report.variants import mixed_reason
from qpp.report.verdict import verdict
from qpp.tracking import schema

__all__ = ["optimal_paths_text", "paper_table_section"]


def _spread(spec: TableSpec, base: VariantStats, imp: VariantStats) -> str:
    pb, pi = spec.paper(base.preset).sd, spec.paper(imp.preset).sd
    return (f"Spread: the paper's SD goes from {pb:.2f} ({esc(base.preset)}) to {pi:.2f} ({esc(imp.preset)}); "
            f"ours from {fmt(base.summary.sd)} to {fmt(imp.summary.sd)}.")


def _curves(ctx: Context, per: dict[str, VariantStats], key: str) -> tuple[dict, dict]:
    curves: dict[str, dict[str, pd.Series]] = {}
    reps: dict[str, str] = {}
    if ctx.store is None:
        return curves, reps
    for preset, v in per.items():
        curves[preset] = ctx.store.many(v.runs["run_id"], key)
        rep = representative_run(v.runs)
        if rep is not None:
            reps[preset] = rep
    return curves, reps


def _restrict(runs: pd.DataFrame, column: str, wanted: Any, what: str, notes: list[str]) -> pd.DataFrame:
    kept = runs[runs[column] == wanted]
    if kept.empty:
        found = ", ".join(sorted(map(str, runs[column].unique())))
        notes.append(f"No run is on {what} {esc(wanted)}; used the runs as they are ({what}: {esc(found)}).")
        return runs
    if len(kept) < len(runs):
        other = runs[runs[column] != wanted]
        names = ", ".join(f"{esc(k)} ({n})" for k, n in other[column].value_counts().items())
        notes.append(f"{len(other)} runs of other {what}s left out: {names}.")
    return kept


def _missing_metrics(per: dict[str, VariantStats], notes: list[str]) -> None:
    for v in per.values():
        if v.missing and v.n:
            notes.append(f"{esc(v.preset)}: metrics not logged by these runs (older schema): "
                         f"{esc(', '.join(v.missing))}; shown as missing.")


def paper_table_section(ctx: Context, cmp: Comparison) -> Section:
    """Table N beside the paper's, its details, the Mann-Whitney test, the verdict and Figure N+1: the paper's table
    ``options.paper`` regenerated from the comparison's experiment and map."""
    spec = PAPER_TABLES[str(cmp.option("paper", cmp.key))]
    spec = dataclasses.replace(spec, key=cmp.experiments[0], map=cmp.map[0] if cmp.map else spec.map)
    title = f"Table {spec.number}: {spec.title}"
    gate = ctx.gate(spec.key, title, [spec.key])
    if gate is not None:
        return gate
    notes: list[str] = []
    runs = _restrict(ctx.experiment(spec.key), "map", spec.map, "map", notes)
    others = runs[~runs["preset"].isin(spec.presets)]
    if len(others):
        notes.append("Runs of presets outside the paper's table left out: " +
                     ", ".join(f"{esc(k)} ({n})" for k, n in others["preset"].value_counts().items()) + ".")
    runs = runs[runs["preset"].isin(spec.presets)]
    refusal = ctx.refusal(spec.key, spec.presets) or mixed_reason(runs, spec.presets, spec.key)
    if refusal is not None:
        return ctx.refused(spec.key, title, refusal)
    per = {p: variant_stats(ctx, runs[runs["preset"] == p], p, spec.key) for p in spec.presets}
    _missing_metrics(per, notes)
    base, imp = per[spec.baseline], per[spec.improved]
    status = "ok" if base.n and imp.n else "partial"

    lines = [f"## {title}", ""]
    lines.append(f"Experiment {esc(spec.key)} on {esc(spec.map)}: " + ", ".join(
        f"{esc(p)} {per[p].n} runs" for p in spec.presets) + f" ({seeds_text(runs)}). "
        f"Episodes to convergence{' on env2 (phase 2)' if spec.transfer else ''}; statistics over converged "
        "runs only, censored runs counted. Figure " + str(spec.figure_number) + " below.")
    lines.append("")
    header = ["Algorithm (paper)", "preset", "paper mean", "paper SD", "paper max", "paper min",
              "our mean", "our SD", "our max", "our min"]
    rows = []
    for row in spec.rows:
        v = per[row.preset]
        ours = stats_cells(v) if v.n else ["no runs"] * 4
        rows.append([esc(row.name), esc(row.preset), f"{row.mean:.2f}", f"{row.sd:.2f}", fmt_int(row.max),
                     fmt_int(row.min), *ours])
    lines += [table(header, rows, ["l", "l"] + ["r"] * 8), ""]
    header = ["preset", "runs", OUTCOME_CONVERGED, "median", "95% CI of mean", "optimal path", "mean path / optimal",
              *COST_HEADERS]
    rows = []
    for p in spec.presets:
        v = per[p]
        rows.append([esc(p), str(v.n), converged_text(v), fmt(v.summary.median, 1), fmt_ci(v.summary.ci),
                     optimal_text(v), known_text(v.over_optimal, v.n, 3, " reaching the goal"), *cost_cells(v)])
    lines += [table(header, rows, ["l", "r", "l", "r", "r", "r", "r", "r", "r", "r"]), "",
              "Optimal path: runs whose final greedy path is as short as the optimal one (all runs); mean path / "
              "optimal: over the runs whose greedy path reaches the goal; env steps: real moves; Q updates: every "
              "update of Q, real and planning (q_updates + planning_updates); train s: wall time of the training "
              "loop (compiled kernels, no logging).", ""]

    u, p = stats.mann_whitney(imp.values, base.values)
    mw = (f"Mann-Whitney U (two-sided, converged runs, {esc(spec.improved)} vs {esc(spec.baseline)}): "
          f"U = {fmt(u, 1)}, p = {fmt_p(p)} (n = {imp.summary.converged}, {base.summary.converged}).")
    p_cens = math.nan
    caps = sorted(set(imp.censor_at) | set(base.censor_at))
    if (imp.summary.censored or base.summary.censored) and len(caps) == 1:
        _, p_cens = stats.mann_whitney_censored(imp.values, imp.summary.censored, base.values,
                                                base.summary.censored, caps[0])
        mw += f" With the censored runs ranked above every converged run: p = {fmt_p(p_cens)}."
    lines += [mw, ""]
    ratio = imp.summary.mean / base.summary.mean if base.summary.converged and imp.summary.converged else math.nan
    ratio_ci = stats.bootstrap_ratio_ci(imp.values, base.values, ctx.n_boot, ctx.rng(spec.key, "ratio"))
    text, short = verdict(spec, base, imp, p, ratio_ci, p_cens)
    lines += [f"**Verdict:** {text}", "", _spread(spec, base, imp), "", differing_text(runs), ""]
    lines += others_lines(ctx, spec.key, spec.presets, f"Table {spec.number}")

    if spec.transfer:
        lines += _source_phase(ctx, spec, runs)
    figs = {}
    order = list(spec.presets)
    paper_means = {r.preset: r.mean for r in spec.rows}
    fig_runs = pd.concat([v.runs for v in per.values()]) if any(v.n for v in per.values()) else runs
    n_text = ", ".join(f"{p} n={per[p].n}" for p in order)
    if spec.figure_number == 2:
        figs[spec.figure] = figures.table_figure(
            fig_runs, order, f"Figure 2 (Table 1, {spec.map}): episodes to convergence of each run; {n_text}",
            paper_means)
    else:
        curves, reps = _curves(ctx, per, schema.TRAIN_PREFIX + schema.STEPS)
        phase = " (phase 2, after training on env1)" if spec.transfer else ""
        figs[spec.figure] = figures.table_figure(
            fig_runs, order, f"episodes to convergence of each run{phase}; {n_text}", paper_means,
            curves=curves, representative=reps, stops=stop_episodes(fig_runs),
            title_b=f"steps per episode on {spec.map}{phase}",
            suptitle=f"Figure {spec.figure_number} (Table {spec.number}, {spec.map})")
    lines.append(f"![Figure {spec.figure_number}: {esc(spec.key)}](figures/{spec.figure})")
    lines.append("")
    if spec.figure_number > 2:
        lines.append(f"Figure {spec.figure_number}: (a) episodes to convergence, one point per run over a box of "
                     "the converged runs (crosses: censored runs at their cap), our mean (filled diamond) beside "
                     "the paper's (hollow); (b) steps per episode, the mean over the runs not yet converged with a 95% "
                     "band (normal interval of the mean), cut where fewer than 5 runs remain; dotted, on the right "
                     "axis: how many runs have not yet converged (a run counts up to its convergence episode, a "
                     "censored one up to its cap).")
    else:
        lines.append("Figure 2: episodes to convergence, one point per run over a box of the converged runs "
                     "(crosses: censored runs at their cap), our mean (filled diamond) beside the paper's (hollow).")
    lines.append("")
    if notes:
        lines += ["Notes: " + " ".join(notes), ""]

    frame = pd.DataFrame([_row_dict(spec, per[p]) for p in spec.presets])
    frame["mannwhitney_u"] = u
    frame["mannwhitney_p"] = p
    frame["mannwhitney_p_censored_last"] = p_cens
    frame["ratio_improved_over_baseline"] = ratio
    frame["ratio_ci_lo"], frame["ratio_ci_hi"] = ratio_ci
    frame["paper_ratio"] = spec.paper_ratio
    pi, pb = spec.paper(spec.improved), spec.paper(spec.baseline)
    def ours(v: VariantStats) -> str:
        if v.summary.converged:
            return fmt(v.summary.mean)
        return f"none converged (cap {', '.join(fmt_int(c) for c in v.censor_at) or '?'})" if v.n else "not run"

    headline = (f"Table {spec.number} ({esc(spec.improved)} vs {esc(spec.baseline)}, {esc(spec.map)}): paper "
                f"{pi.mean:.2f} vs {pb.mean:.2f} episodes ({spec.paper_ratio:.2f}x); ours {ours(imp)} vs {ours(base)}"
                + (f" ({ratio:.2f}x" if math.isfinite(ratio) else " (") +
                f"{'; ' if math.isfinite(ratio) else ''}{imp.summary.converged}/{imp.n} and "
                f"{base.summary.converged}/{base.n} converged): {short}" + optimal_paths_text(spec, imp, base) + ".")
    return Section(spec.key, title, "\n".join(lines), figures=figs, tables={spec.key: frame}, status=status,
                   headline=headline)


def optimal_paths_text(spec: TableSpec, imp: VariantStats, base: VariantStats) -> str:
    """The headline's count of runs that END on an optimal path ('converged' says only that the greedy path stopped
    changing length): '; q ends on an optimal env2 path in 9 of 50 runs, dyna_q in 40 of 50'; '' when neither
    variant logged it."""
    parts = []
    for v in (base, imp):
        k, known = v.optimal
        if known:
            parts.append((v.preset, k, known))
    if not parts:
        return ""
    (p0, k0, n0), rest = parts[0], parts[1:]
    return (f"; {esc(p0)} ends on an optimal {esc(spec.map)} path in {k0} of {n0} runs"
            + "".join(f", {esc(p)} in {k} of {n}" for p, k, n in rest))


def _row_dict(spec: TableSpec, v: VariantStats) -> dict[str, Any]:
    s = v.summary
    paper = spec.paper(v.preset)
    return {
        "table": spec.number, "preset": v.preset, "paper_name": paper.name, "paper_mean": paper.mean,
        "paper_sd": paper.sd, "paper_max": paper.max, "paper_min": paper.min, "runs": s.n,
        OUTCOME_CONVERGED: s.converged, "censored": s.censored, "unknown": s.unknown,
        "censored_at": ";".join(fmt_int(c) for c in v.censor_at), "mean": s.mean, "sd": s.sd, "max": s.max,
        "min": s.min, "median": s.median, "ci_lo": s.ci[0], "ci_hi": s.ci[1], "optimal_paths": v.optimal[0],
        "optimal_known": v.optimal[1], schema.PATH_OVER_OPTIMAL: v.over_optimal[0],
        schema.TRAIN_SECONDS: v.train_seconds[0], schema.ENV_STEPS: v.env_steps[0], "updates": v.updates[0],
    }


def _source_phase(ctx: Context, spec: TableSpec, runs: pd.DataFrame) -> list[str]:
    """Table 4's context: the first phase on env1 (metrics ``source/...``)."""
    header = ["preset", "runs", "converged on env1", "mean", "SD", "max", "min", "median", "95% CI of mean"]
    rows = []
    censored = 0
    for p in spec.presets:
        v = variant_stats(ctx, runs[runs["preset"] == p], p, spec.key, prefix=schema.SOURCE_PREFIX)
        censored += v.summary.censored
        if schema.SOURCE_PREFIX + schema.CONVERGED in v.missing and v.summary.unknown == v.n:
            rows.append([esc(p), str(v.n), "not logged", *["–"] * 6])
            continue
        rows.append([esc(p), str(v.n), converged_text(v), *stats_cells(v), fmt(v.summary.median, 1),
                     fmt_ci(v.summary.ci)])
    source = ", ".join(sorted(map(str, runs.get(tag_column(schema.SOURCE_MAP), pd.Series(dtype=object)).dropna().unique())))
    return [f"Context, phase 1 (training on {esc(source or 'the source map')} until convergence, before the Q "
            "table moves to env2; metrics source/...):", "",
            table(header, rows, ["l", "r", "l"] + ["r"] * 6), "",
            *([f"{censored} runs have a censored phase 1: they start phase 2 from an unconverged Q table.", ""]
              if censored else [])]

