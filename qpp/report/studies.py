"""Extra studies beyond the paper, reported when their experiments are in the store: Moving AI maps, scaling.

* ``movingai``: per map, scenario and preset, episodes to convergence and the learned path's length over
  the scenario's optimal length (param ``map.scen_index``, ``map.moves``; metrics ``path_over_optimal``,
  ``optimal_length``).
* ``scaling``: random maps of growing size (param ``map.random.size``); episodes, environment steps,
  Q updates and train seconds against the number of free cells (metric ``free_cells`` if logged, else
  size^2 - round(density size^2), the obstacle count `qpp.maps.random_map` draws), fitted power laws on
  log-log axes, and the share-set growth of the chain presets.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from qpp.report import figures, stats
from qpp.report.core import Context, Section, converged_text, known_text, optimal_text, seeds_text, variant_stats
from qpp.report.load import metric, param
from qpp.report.md import esc, fmt, fmt_ci, fmt_int, table

__all__ = ["movingai_section", "scaling_section"]

MOVINGAI = "movingai"
SCALING = "scaling"

QUANTITIES = (("episodes", "episodes to convergence"), ("env_steps", "environment steps"),
              ("q_updates", "Q updates"), ("train_seconds", "train seconds"))
"""The scaling study's quantities (columns of the points frame) and their labels."""


def movingai_section(ctx: Context) -> Section:
    """Per map, scenario and preset: episodes to convergence and learned path length over the optimal."""
    title = "Moving AI benchmark maps"
    gate = ctx.gate(MOVINGAI, title, [MOVINGAI])
    if gate is not None:
        return gate
    runs = ctx.experiment(MOVINGAI).copy()
    if "tags.qpp.map_family" in runs.columns:  # the map without its -scen<i> suffix; the scenario has its column
        runs["map"] = runs["tags.qpp.map_family"].where(runs["tags.qpp.map_family"].notna(), runs["map"])
    sample = param(runs, "map.scen_sample").map(lambda k: None if k is None else f"sample {k}")
    runs["_scen"] = param(runs, "map.scen_index").fillna(sample).fillna("–").astype(str)
    runs["_moves"] = param(runs, "map.moves").fillna("–").astype(str)
    runs["_optimum"] = optimum_kind(runs)
    header = ["map", "scenario", "moves", "preset", "runs", "converged", "mean episodes", "median", "95% CI of mean",
              "optimal length", "mean path / optimal", "optimal path"]
    rows, records = [], []
    for (m, scen, moves, preset), part in runs.groupby(["map", "_scen", "_moves", "preset"], sort=True):
        v = variant_stats(ctx, part, preset, f"{MOVINGAI}/{m}/{scen}/{moves}")
        opt = metric(part, "optimal_length").dropna()
        opt_text = fmt(opt.iloc[0], 2) if len(opt) and opt.nunique() == 1 else (
            "varies" if len(opt) else "not logged")
        rows.append([esc(m), esc(scen), esc(moves), esc(preset), str(v.n), converged_text(v), fmt(v.summary.mean),
                     fmt(v.summary.median, 1), fmt_ci(v.summary.ci), opt_text,
                     known_text(v.over_optimal, v.n, 3, " reaching the goal"), optimal_text(v)])
        records.append({"map": m, "scen_index": scen, "moves": moves, "preset": preset, "runs": v.n,
                        "converged": v.summary.converged, "censored": v.summary.censored, "mean": v.summary.mean,
                        "median": v.summary.median, "ci_lo": v.summary.ci[0], "ci_hi": v.summary.ci[1],
                        "optimal_length": opt.iloc[0] if len(opt) else math.nan,
                        "path_over_optimal": v.over_optimal[0], "optimal_paths": v.optimal[0]})
    summary_header = ["map", "moves", "scored against", "preset", "runs", "converged", "median episodes",
                      "mean path / optimal", "optimal path"]
    summary_rows = []
    for (m, moves, optimum, preset), part in runs.groupby(["map", "_moves", "_optimum", "preset"], sort=True):
        v = variant_stats(ctx, part, preset, f"{MOVINGAI}/{m}/all/{moves}/{optimum}")
        summary_rows.append([esc(m), esc(moves), esc(optimum), esc(preset), str(v.n), converged_text(v),
                             fmt(v.summary.median, 1), known_text(v.over_optimal, v.n, 3, " reaching the goal"),
                             optimal_text(v)])
    md = [f"## {title}", "",
          f"Experiment {MOVINGAI} ({seeds_text(runs)}): each Moving AI scenario's start and goal, with 4 and with 8 "
          "moves. Each row names the optimum it is scored against: with 4 moves the fewest-moves path (BFS); with 8 "
          "moves and Eq. 11's -1 per move (`map.diagonal_cost: 1`) the fewest-moves path over the 8 moves, which is "
          "what that reward makes optimal; with `map.diagonal_cost: sqrt2` the octile length (the scenario's own).",
          "", "Per map and preset, over all its sampled scenarios and seeds:", "",
          table(summary_header, summary_rows, ["l", "r", "l", "l", "r", "l", "r", "r", "r"]), "",
          "Per scenario:", "",
          table(header, rows, ["l", "r", "r", "l", "r", "l"] + ["r"] * 6), ""]
    return Section(MOVINGAI, title, "\n".join(md), tables={MOVINGAI: pd.DataFrame(records)})


def optimum_kind(runs: pd.DataFrame) -> pd.Series:
    """Which optimum each run is scored against (SPEC 1, 8): fewest moves, or octile with diagonal_cost sqrt2."""
    moves = param(runs, "map.moves").astype(str)
    cost = param(runs, "map.diagonal_cost").fillna("1").astype(str)
    return pd.Series(np.where(moves == "8", np.where(cost == "sqrt2", "octile length", "fewest moves (8)"),
                              "fewest moves (4)"), index=runs.index)


def free_cells(runs: pd.DataFrame) -> pd.Series:
    """Free cells of each run's random map: metric free_cells, else size^2 - round(density size^2)."""
    logged = metric(runs, "free_cells")
    size = pd.to_numeric(param(runs, "map.random.size"), errors="coerce")
    density = pd.to_numeric(param(runs, "map.random.density"), errors="coerce")
    n = size * size
    blocked = np.minimum(np.round(density * n), n - 2)
    return logged.where(logged.notna(), n - blocked)


def _scaling_costs(runs: pd.DataFrame) -> list[str]:
    """Per preset and map size, over every run (censored ones too): what a run costs until it stops."""
    header = ["preset", "size", "free cells", "runs", "converged", "median episodes (converged)",
              "mean env steps", "mean Q updates", "mean train s", "max train s"]
    rows = []
    for (preset, size), part in runs.groupby(["preset", "size"], sort=True):
        conv = part[part["outcome"] == "converged"]
        secs = metric(part, "train_seconds")
        rows.append([esc(preset), fmt_int(size), fmt_int(part["free_cells"].iloc[0]), str(len(part)),
                     f"{len(conv)}/{len(part)}", fmt(conv["episodes"].median(), 1) if len(conv) else "–",
                     fmt_int(round(metric(part, "env_steps").mean())), fmt_int(round(metric(part, "q_updates").mean())),
                     fmt(secs.mean(), 2), fmt(secs.max(), 2)])
    return ["Cost per run until it stops, every run (censored ones included: a run stops at convergence, at "
            "train.max_episodes or at the step budget train.max_total_steps):", "",
            table(header, rows, ["l"] + ["r"] * 9), ""]


def scaling_section(ctx: Context) -> Section:
    """Episodes, env steps, Q updates and train seconds against free cells, log-log slopes, share-set growth."""
    title = "Scaling with map size"
    gate = ctx.gate(SCALING, title, [SCALING])
    if gate is not None:
        return gate
    runs = ctx.experiment(SCALING).copy()
    runs["size"] = pd.to_numeric(param(runs, "map.random.size"), errors="coerce")
    runs["free_cells"] = free_cells(runs)
    no_size = runs["free_cells"].isna()
    notes = []
    if no_size.any():
        notes.append(f"{int(no_size.sum())} runs without map.random.size or free_cells left out.")
    runs = runs[~no_size]
    conv = runs[runs["outcome"] == "converged"]
    points = pd.DataFrame({
        "preset": conv["preset"], "size": conv["size"], "free_cells": conv["free_cells"],
        "episodes": conv["episodes"], "env_steps": metric(conv, "env_steps"), "q_updates": metric(conv, "q_updates"),
        "train_seconds": metric(conv, "train_seconds"),
    })
    cens = runs[runs["outcome"] == "censored"]
    censored = pd.DataFrame({  # stopped at their cap: drawn hollow in the figure, outside the fits
        "preset": cens["preset"], "size": cens["size"], "free_cells": cens["free_cells"],
        "episodes": pd.to_numeric(cens["censor_at"], errors="coerce"), "env_steps": metric(cens, "env_steps"),
        "q_updates": metric(cens, "q_updates"), "train_seconds": metric(cens, "train_seconds"),
    })
    fits, rows = [], []
    for preset in sorted(runs["preset"].unique()):
        part = runs[runs["preset"] == preset]
        pts = points[points["preset"] == preset]
        v = variant_stats(ctx, part, preset, SCALING)
        cells = [esc(preset), converged_text(v),
                 ", ".join(fmt_int(s) for s in sorted(part["size"].dropna().unique()))]
        for col, _ in QUANTITIES:
            slope, intercept, k = stats.loglog_slope(pts["free_cells"], pts[col])
            fits.append({"preset": preset, "quantity": col, "slope": slope, "intercept": intercept, "points": k})
            cells.append(fmt(slope))
        rows.append(cells)
    fits_df = pd.DataFrame(fits, columns=["preset", "quantity", "slope", "intercept", "points"])
    header = ["preset", "converged", "sizes", *[f"slope: {label}" for _, label in QUANTITIES]]
    md = [f"## {title}", "",
          f"Experiment {SCALING} ({seeds_text(runs)}): random square maps (param map.random.size). Each slope is the "
          "least-squares fit of log10(quantity) on log10(free cells) over the converged runs (numpy polyfit); a "
          "slope of 1 means linear growth in the number of free cells.", "",
          table(header, rows, ["l", "l", "l"] + ["r"] * len(QUANTITIES)), ""]
    md += _scaling_costs(runs)
    figs = {}
    if not points.empty or not censored.empty:
        figs["scaling.png"] = figures.scaling(points, fits_df, QUANTITIES, censored=censored)
        md += ["![Scaling: quantities against free cells, log-log](figures/scaling.png)", ""]
    else:
        md += ["No converged run: no scaling figure.", ""]
    chains = param(runs, "algorithm.chains.enabled").astype(str).str.lower() == "true"
    if ctx.store is not None and chains.any():
        curves: dict[str, dict[int, dict]] = {}
        for (preset, size), part in runs[chains].groupby(["preset", "size"]):
            found = ctx.store.many(part["run_id"], "train/share_set_length")
            if found:
                curves.setdefault(preset, {})[int(size)] = found
        if curves:
            figs["scaling_share_set.png"] = figures.share_set(curves)
            md += ["![Share-set growth per episode](figures/scaling_share_set.png)", "",
                   "Share-set growth: train/share\\_set\\_length per episode (mean over the runs still training, "
                   "95% band), per map size, for the presets with the chain update.", ""]
    if notes:
        md += ["Notes: " + " ".join(notes), ""]
    return Section(SCALING, title, "\n".join(md), figures=figs,
                   tables={SCALING: points, "scaling_slopes": fits_df})
