"""Sections of the paper's results: Figure 1 (the maps), Tables 1-4 with Figures 2-5, the ablations, the baselines.

Each section is one function of the `Context` that returns a `Section`; a missing experiment gives a
section that says "not run" and the command that runs it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from qpp.report import figures, stats
from qpp.report.core import (Context, Section, VariantStats, converged_text, differing_text, known_text,
                             optimal_text, others_lines, representative_run, seeds_text, stats_cells, variant_stats)
from qpp.report.load import param
from qpp.report.md import esc, fmt, fmt_ci, fmt_int, fmt_p, slug, table
from qpp.report.variants import mixed_keys, run_params
from qpp.report.paper import (ABLATION_LADDER, ABLATION_LOO, BASELINE_ORDER, BASELINES, LADDER, LOO, LOO_FULL,
                              PAPER_RUNS, TABLES, Rung, TableSpec)

__all__ = ["ablation_section", "baselines_section", "maps_section", "paper_table_section", "verdict"]

ALPHA = 0.05
"""Significance level of the verdicts' direction."""


# --------------------------------------------------------------------------------------------------
# Tables 1-4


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


def _mixed(runs: pd.DataFrame, presets: Sequence[str], experiment: str) -> str | None:
    """Why a table's runs cannot be compared (None when they can): a preset with runs of two variants, or
    presets that differ in a shared key (train, convergence, map, transfer source)."""
    firsts, counts, by = [], [], []
    for p in presets:
        part = runs[runs["preset"] == p]
        if part["variant"].nunique() > 1:  # the selection keeps one variant per map: two maps of one name
            keys = mixed_keys([run_params(r) for r in part.filter(like="params.").to_dict("records")])
            return f"the runs of {p} in {experiment} differ in {'; '.join(keys) or 'their map'}"
        if len(part):
            firsts.append(run_params(part.filter(like="params.").iloc[0].to_dict()))
            counts.append(len(part))
            by.append(p)
    keys = mixed_keys(firsts, counts, only=("train.", "convergence.", "map.", "experiment.transfer."))
    if keys:
        return (f"its presets ({', '.join(by)}) were run with different settings: {'; '.join(keys)}; run them "
                f"with the same settings (python -m pipelines.train -m experiment={experiment})")
    return None


def _missing_metrics(per: dict[str, VariantStats], notes: list[str]) -> None:
    for v in per.values():
        if v.missing and v.n:
            notes.append(f"{esc(v.preset)}: metrics not logged by these runs (older schema): "
                         f"{esc(', '.join(v.missing))}; shown as missing.")


def paper_table_section(ctx: Context, spec: TableSpec) -> Section:
    """Table N beside the paper's, its details, the Mann-Whitney test, the verdict and Figure N+1."""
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
    refusal = ctx.refusal(spec.key, spec.presets) or _mixed(runs, spec.presets, spec.key)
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
    header = ["preset", "runs", "converged", "median", "95% CI of mean", "optimal path", "mean path / optimal",
              "mean train s"]
    rows = []
    for p in spec.presets:
        v = per[p]
        rows.append([esc(p), str(v.n), converged_text(v), fmt(v.summary.median, 1), fmt_ci(v.summary.ci),
                     optimal_text(v), known_text(v.over_optimal, v.n, 3, " reaching the goal"),
                     known_text(v.train_seconds, v.n, 3)])
    lines += [table(header, rows, ["l", "r", "l", "r", "r", "r", "r", "r"]), "",
              "Optimal path: runs whose final greedy path is as short as the optimal one (all runs); mean path / "
              "optimal: over the runs whose greedy path reaches the goal; train s: wall time of the training loop "
              "(compiled kernels, no logging).", ""]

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
        curves, reps = _curves(ctx, per, "train/steps")
        phase = " (phase 2, after training on env1)" if spec.transfer else ""
        figs[spec.figure] = figures.table_figure(
            fig_runs, order, f"episodes to convergence of each run{phase}; {n_text}", paper_means,
            curves=curves, representative=reps,
            title_b=f"steps per episode on {spec.map}{phase}",
            suptitle=f"Figure {spec.figure_number} (Table {spec.number}, {spec.map})")
    lines.append(f"![Figure {spec.figure_number}: {esc(spec.key)}](figures/{spec.figure})")
    lines.append("")
    if spec.figure_number > 2:
        lines.append(f"Figure {spec.figure_number}: (a) episodes to convergence, one point per run over a box of "
                     "the converged runs (crosses: censored runs at their cap), our mean (filled diamond) beside "
                     "the paper's (hollow); (b) steps per episode, the mean over the runs still training with a 95% "
                     "band (normal interval of the mean), cut where fewer than 5 runs remain; dotted, on the right "
                     "axis: how many runs are still training (runs stop at convergence).")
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
                f"{base.summary.converged}/{base.n} converged): {short}.")
    return Section(spec.key, title, "\n".join(lines), figures=figs, tables={spec.key: frame}, status=status,
                   headline=headline)


def _row_dict(spec: TableSpec, v: VariantStats) -> dict[str, Any]:
    s = v.summary
    paper = spec.paper(v.preset)
    return {
        "table": spec.number, "preset": v.preset, "paper_name": paper.name, "paper_mean": paper.mean,
        "paper_sd": paper.sd, "paper_max": paper.max, "paper_min": paper.min, "runs": s.n,
        "converged": s.converged, "censored": s.censored, "unknown": s.unknown,
        "censored_at": ";".join(fmt_int(c) for c in v.censor_at), "mean": s.mean, "sd": s.sd, "max": s.max,
        "min": s.min, "median": s.median, "ci_lo": s.ci[0], "ci_hi": s.ci[1], "optimal_paths": v.optimal[0],
        "optimal_known": v.optimal[1], "path_over_optimal": v.over_optimal[0], "train_seconds": v.train_seconds[0],
        "env_steps": v.env_steps[0],
    }


def _source_phase(ctx: Context, spec: TableSpec, runs: pd.DataFrame) -> list[str]:
    """Table 4's context: the first phase on env1 (metrics ``source/...``)."""
    header = ["preset", "runs", "converged on env1", "mean", "SD", "max", "min", "median", "95% CI of mean"]
    rows = []
    censored = 0
    for p in spec.presets:
        v = variant_stats(ctx, runs[runs["preset"] == p], p, spec.key, prefix="source/")
        censored += v.summary.censored
        if "source/converged" in v.missing and v.summary.unknown == v.n:
            rows.append([esc(p), str(v.n), "not logged", *["–"] * 6])
            continue
        rows.append([esc(p), str(v.n), converged_text(v), *stats_cells(v), fmt(v.summary.median, 1),
                     fmt_ci(v.summary.ci)])
    source = ", ".join(sorted(map(str, runs.get("tags.qpp.source_map", pd.Series(dtype=object)).dropna().unique())))
    return [f"Context, phase 1 (training on {esc(source or 'the source map')} until convergence, before the Q "
            "table moves to env2; metrics source/...):", "",
            table(header, rows, ["l", "r", "l"] + ["r"] * 6), "",
            *([f"{censored} runs have a censored phase 1: they start phase 2 from an unconverged Q table.", ""]
              if censored else [])]


# --------------------------------------------------------------------------------------------------
# Figure 1


def _greedy(q: np.ndarray, grid: Any, max_steps: int) -> list[tuple[int, int]]:
    """The greedy path of Q from the start (lowest action index on ties; stops at goal, revisit, max_steps)."""
    cell, path, seen = grid.start, [grid.start], {grid.start}
    for _ in range(max_steps):
        if cell == grid.goal:
            break
        a = int(np.argmax(q[grid.index(cell)]))
        cell = grid.step(cell, a)
        if cell in seen:
            break
        seen.add(cell)
        path.append(cell)
    return path


def _conf_map(name: str) -> Any | None:
    from omegaconf import OmegaConf

    from qpp.maps import load_map
    from qpp.report.core import CONF_DIR

    path = CONF_DIR / "map" / f"{name}.yaml"
    if not path.is_file():
        return None
    try:
        return load_map(OmegaConf.load(path))
    except Exception:  # noqa: BLE001 - an unloadable config: the panel says so
        return None


def _learned(ctx: Context, name: str) -> tuple[Any | None, list | None, str]:
    """(grid, learned path, label) from a FINISHED run on map `name` (table2's sspfq first)."""
    from omegaconf import OmegaConf

    from qpp.maps import load_map

    runs = ctx.runs[ctx.runs["used"] & (ctx.runs["map"] == name)]
    if runs.empty or ctx.store is None:
        return None, None, "no run on this map in the store" if ctx.store is not None else "no tracking store"
    rank = (runs["outcome"] != "converged").astype(int) * 4 + (runs["experiment"] != "table2").astype(int) * 2 \
        + (runs["preset"] != "sspfq").astype(int)
    runs = runs.assign(_r=rank, _s=pd.to_numeric(runs["seed"], errors="coerce")).sort_values(["_r", "_s"])
    for _, run in runs.head(5).iterrows():
        cfg_path = ctx.store.artifact(run["run_id"], "config.yaml")
        q_path = ctx.store.artifact(run["run_id"], "q_table.npy")
        if cfg_path is None or q_path is None:
            continue
        try:
            cfg = OmegaConf.load(cfg_path)
            grid = load_map(cfg.map)
            q = np.load(q_path, allow_pickle=False)
        except Exception:  # noqa: BLE001 - try the next run
            continue
        if q.shape[0] != grid.n_cells:
            continue
        steps = cfg.get("train", {}).get("max_steps") or 10 * grid.n_free
        path = _greedy(q, grid, int(steps))
        reached = "" if path[-1] == grid.goal else ", misses the goal"
        return grid, path, (f"learned: {run['preset']} seed {run['seed']} ({run['experiment']}{reached})")
    return None, None, "no readable q_table.npy artifact"


def maps_section(ctx: Context) -> Section:
    """Figure 1: env1 and env2 with obstacles, start, goal, the optimal path and one learned path."""
    from qpp.maps import shortest_path

    title = "Figure 1: the maps"
    panels, lines = [], []
    for name in ("env1", "env2"):
        grid, path, label = _learned(ctx, name)
        if grid is None:
            grid = _conf_map(name)
            if grid is None:
                lines.append(f"- {name}: no run and no conf/map/{name}.yaml; not drawn.")
                continue
            lines.append(f"- {name}: {esc(label)}; the map from conf/map/{name}.yaml, without a learned path.")
            paths = {}
        else:
            paths = {label: path}
            lines.append(f"- {name}: {esc(label)}, greedy path of its q_table.npy artifact.")
        opt = shortest_path(grid)
        paths["optimal (BFS)" if grid.moves == 4 else "optimal (octile A*)"] = list(opt.path) if opt else None
        free = grid.n_free
        panels.append((grid, paths, f"{name}: {grid.H} x {grid.W}, {grid.n_cells - free} blocked, "
                                    f"optimal {opt.steps if opt else '?'} steps"))
    figs = {}
    md = [f"## {title}", ""]
    if panels:
        figs["fig1_env1_env2.png"] = figures.maps(
            panels, "Figure 1: env1 (left) and env2 (right); S start, G goal, optimal and learned greedy paths")
        md += ["Our own maps (SPEC 7; the paper's are not in its text). env2 differs from env1 in two cells.", "",
               *lines, "", "![Figure 1: env1 and env2](figures/fig1_env1_env2.png)", ""]
    else:
        md += [*lines, ""]
    return Section("maps", title, "\n".join(md), figures=figs, status="ok" if panels else "partial")


# --------------------------------------------------------------------------------------------------
# Ablations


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
    col = v.runs.get("metrics.n_subtargets")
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


def _ladder(ctx: Context, runs: pd.DataFrame, where: str, heading: str
            ) -> tuple[list[str], pd.DataFrame | None, pd.DataFrame | None, str]:
    members, missing, per = _member_rows(ctx, runs, LADDER, f"{ABLATION_LADDER}{where}")
    header = ["rung", "switches", "runs", "converged", "mean", "SD", "median", "95% CI of mean", "vs",
              "own effect (Δ mean)", "95% CI of Δ", "p (vs parent)", "runs with sub-targets"]
    rows, records = [], []
    for r in members:
        v = per[r.preset]
        ref = per.get(r.parent) if r.parent else None
        delta, ci, p = _effect(ctx, v, ref, f"{ABLATION_LADDER}{where}")
        parent = next((x.label for x in LADDER if x.preset == r.parent), "–") if r.parent else "–"
        if r.parent and ref is None:
            parent += " (not run)"
        rows.append([esc(r.label), esc(r.switches), str(v.n), converged_text(v), fmt(v.summary.mean),
                     fmt(v.summary.sd), fmt(v.summary.median, 1), fmt_ci(v.summary.ci), esc(parent),
                     _effect_text(delta, v, ref), fmt_ci(ci), fmt_p(p), _with_subtargets(v)])
        records.append({"preset": r.preset, "parent": r.parent, "runs": v.n, "converged": v.summary.converged,
                        "censored": v.summary.censored, "mean": v.summary.mean, "sd": v.summary.sd,
                        "median": v.summary.median, "ci_lo": v.summary.ci[0], "ci_hi": v.summary.ci[1],
                        "effect": delta, "effect_ci_lo": ci[0], "effect_ci_hi": ci[1], "p": p})
    md = [heading, "",
          f"Experiment {esc(ABLATION_LADDER)} ({esc(_map_text(runs))}, {seeds_text(runs)}): the paper's switches added one at a time. "
          "A rung's own effect is its mean minus its parent's (the rung it adds one switch to; B is a side "
          "branch off L, and C builds on L); negative means the switch saves episodes. Means over converged "
          "runs; intervals are percentile bootstraps; p is the two-sided Mann-Whitney U against the parent.", "",
          table(header, rows, ["l", "l", "r", "l"] + ["r"] * 4 + ["l", "r", "r", "r", "r"]), "",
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
    header = ["member", "removed", "runs", "converged", "mean", "SD", "median", "95% CI of mean",
              "effect of removing (member − full)", "95% CI", "p (vs full)", "runs with sub-targets"]
    rows, records = [], []
    for r in members:
        v = per[r.preset]
        ref = full if r.preset != LOO_FULL else None
        delta, ci, p = _effect(ctx, v, ref, f"{ABLATION_LOO}{where}")
        rows.append([esc(r.label), esc(r.switches), str(v.n), converged_text(v), fmt(v.summary.mean),
                     fmt(v.summary.sd), fmt(v.summary.median, 1), fmt_ci(v.summary.ci), _effect_text(delta, v, ref),
                     fmt_ci(ci), fmt_p(p), _with_subtargets(v)])
        records.append({"preset": r.preset, "runs": v.n, "converged": v.summary.converged,
                        "censored": v.summary.censored, "mean": v.summary.mean, "sd": v.summary.sd,
                        "median": v.summary.median, "ci_lo": v.summary.ci[0], "ci_hi": v.summary.ci[1],
                        "effect": delta, "effect_ci_lo": ci[0], "effect_ci_hi": ci[1], "p": p})
    md = [heading, "",
          f"Experiment {esc(ABLATION_LOO)} ({esc(_map_text(runs))}, {seeds_text(runs)}): dyna\\_sspfq with one switch removed each. A "
          "switch's effect is the member's mean minus the full algorithm's; positive means removing it costs "
          "episodes (the switch helps).", "",
          table(header, rows, ["l", "l", "r", "l"] + ["r"] * 8), "", SUBTARGET_NOTE, ""]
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


def ablation_section(ctx: Context) -> Section:
    """The ladder and leave-one-out tables (each switch's own effect) per map, the chart, and the effects table."""
    from qpp.report.robust import ablation_effects

    title = "Ablations"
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
            line = ctx.refusal(name, presets) or _mixed(runs, presets, name)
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


# --------------------------------------------------------------------------------------------------
# Baselines


def baselines_section(ctx: Context) -> Section:
    """The classical baselines beside q and dyna_sspfq, same loop and convergence criterion."""
    title = "Classical baselines"
    gate = ctx.gate("baselines", title, [BASELINES])
    if gate is not None:
        return gate
    runs = ctx.experiment(BASELINES)
    presets = [p for p in BASELINE_ORDER if (runs["preset"] == p).any()]
    presets += sorted(set(runs["preset"]) - set(presets))
    refusal = ctx.refusal(BASELINES, [*BASELINE_ORDER, *presets]) or _mixed(runs, presets, BASELINES)
    if refusal is not None:
        return ctx.refused("baselines", title, refusal)
    per = {p: variant_stats(ctx, runs[runs["preset"] == p], p, BASELINES) for p in presets}
    ref = per.get("q")
    header = ["preset", "runs", "converged", "mean", "SD", "median", "95% CI of mean", "p (vs q)", "optimal path",
              "mean path / optimal", "mean train s", "mean env steps", "mean planning updates"]
    rows, records = [], []
    for p in presets:
        v = per[p]
        pval = stats.mann_whitney(v.values, ref.values)[1] if ref is not None and p != "q" else math.nan
        rows.append([esc(p), str(v.n), converged_text(v), fmt(v.summary.mean), fmt(v.summary.sd),
                     fmt(v.summary.median, 1), fmt_ci(v.summary.ci), fmt_p(pval), optimal_text(v),
                     known_text(v.over_optimal, v.n, 3, " reaching the goal"), known_text(v.train_seconds, v.n, 3),
                     fmt(v.env_steps[0], 0), fmt(v.planning_updates[0], 0)])
        records.append({"preset": p, "runs": v.n, "converged": v.summary.converged, "censored": v.summary.censored,
                        "mean": v.summary.mean, "sd": v.summary.sd, "median": v.summary.median,
                        "ci_lo": v.summary.ci[0], "ci_hi": v.summary.ci[1], "p_vs_q": pval,
                        "train_seconds": v.train_seconds[0], "env_steps": v.env_steps[0]})
    missing = [p for p in BASELINE_ORDER if p not in per]
    md = [f"## {title}", "",
          f"Experiment {BASELINES} (env1, {seeds_text(runs)}): Dyna-Q (Sutton & Barto 8.2), prioritized sweeping "
          "(8.4) and Watkins's Q(lambda) (12.10), which the paper does not compare with, in the same loop with the "
          "same convergence criterion. p: two-sided Mann-Whitney U of the converged runs against q.", "",
          table(header, rows, ["l", "r", "l"] + ["r"] * 10), ""]
    if missing:
        md += ["Not run: " + ", ".join(esc(p) for p in missing) + ".", ""]
    md += [differing_text(runs), "", *others_lines(ctx, BASELINES, what="the baselines table")]
    return Section("baselines", title, "\n".join(md), tables={"baselines": pd.DataFrame(records)},
                   status="ok" if not missing else "partial")


def paper_sections() -> list:
    """The section functions of Tables 1-4, in order."""
    return [lambda ctx, spec=spec: paper_table_section(ctx, spec) for spec in TABLES]
