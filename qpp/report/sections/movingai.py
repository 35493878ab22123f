"""Section "Moving AI benchmark maps": per map, scenario and preset, episodes to convergence and the learned
path's length over the scenario's optimal length (params ``map.scen_index``, ``map.moves``; metrics
``path_over_optimal``, ``optimal_length``), each row naming the optimum it is scored against.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, fmt_ci, table
from qpp.report.runs import OUTCOME_CONVERGED, metric, param, tag_column
from qpp.report.summary import (COST_HEADERS, converged_text, cost_cells, cost_record, known_text, optimal_text,
                                seeds_text, variant_stats)
from qpp.report.variants import mixed_maps
from qpp.tracking import schema

__all__ = ["movingai_section", "optimum_kind"]

MOVINGAI = "movingai"


def movingai_section(ctx: Context, cmp: Comparison) -> Section:
    """Per map, scenario and preset: episodes to convergence and learned path length over the optimal."""
    name = cmp.experiments[0]
    title = "Moving AI benchmark maps"
    gate = ctx.gate(name, title, [name])
    if gate is not None:
        return gate
    runs = ctx.experiment(name).copy()
    family = tag_column(schema.MAP_FAMILY)
    if family in runs.columns:  # the map without its -scen<i> suffix; the scenario has its column
        runs["map"] = runs[family].where(runs[family].notna(), runs["map"])
    sample = param(runs, "map.scen_sample").map(lambda k: None if k is None else f"sample {k}")
    runs["_scen"] = param(runs, "map.scen_index").fillna(sample).fillna("–").astype(str)
    runs["_moves"] = param(runs, "map.moves").fillna("–").astype(str)
    runs["_optimum"] = optimum_kind(runs)
    mixed = mixed_maps(runs, MOVINGAI, by=("map", "_scen", "_moves"))
    if mixed is not None:  # a row would pool runs of an edited map: one line, no numbers
        return ctx.refused(MOVINGAI, title, mixed)
    header = ["map", "scenario", "moves", "preset", "runs", OUTCOME_CONVERGED, "mean episodes", "median",
              "95% CI of mean", "optimal length", "mean path / optimal", "optimal path", *COST_HEADERS]
    rows, records = [], []
    for (m, scen, moves, preset), part in runs.groupby(["map", "_scen", "_moves", "preset"], sort=True):
        v = variant_stats(ctx, part, preset, f"{name}/{m}/{scen}/{moves}")
        opt = metric(part, schema.OPTIMAL_LENGTH).dropna()
        opt_text = fmt(opt.iloc[0], 2) if len(opt) and opt.nunique() == 1 else (
            "varies" if len(opt) else "not logged")
        rows.append([esc(m), esc(scen), esc(moves), esc(preset), str(v.n), converged_text(v), fmt(v.summary.mean),
                     fmt(v.summary.median, 1), fmt_ci(v.summary.ci), opt_text,
                     known_text(v.over_optimal, v.n, 3, " reaching the goal"), optimal_text(v), *cost_cells(v)])
        records.append({"map": m, "scen_index": scen, "moves": moves, "preset": preset, "runs": v.n,
                        OUTCOME_CONVERGED: v.summary.converged, "censored": v.summary.censored, "mean": v.summary.mean,
                        "median": v.summary.median, "ci_lo": v.summary.ci[0], "ci_hi": v.summary.ci[1],
                        schema.OPTIMAL_LENGTH: opt.iloc[0] if len(opt) else math.nan,
                        schema.PATH_OVER_OPTIMAL: v.over_optimal[0], "optimal_paths": v.optimal[0], **cost_record(v)})
    summary_header = ["map", "moves", "scored against", "preset", "runs", OUTCOME_CONVERGED, "median episodes",
                      "mean path / optimal", "optimal path", *COST_HEADERS]
    summary_rows = []
    for (m, moves, optimum, preset), part in runs.groupby(["map", "_moves", "_optimum", "preset"], sort=True):
        v = variant_stats(ctx, part, preset, f"{name}/{m}/all/{moves}/{optimum}")
        summary_rows.append([esc(m), esc(moves), esc(optimum), esc(preset), str(v.n), converged_text(v),
                             fmt(v.summary.median, 1), known_text(v.over_optimal, v.n, 3, " reaching the goal"),
                             optimal_text(v), *cost_cells(v)])
    md = [f"## {title}", "",
          f"Experiment {name} ({seeds_text(runs)}): each Moving AI scenario's start and goal, with 4 and with 8 "
          "moves. Each row names the optimum it is scored against: with 4 moves the fewest-moves path (BFS); with 8 "
          "moves and Eq. 11's -1 per move (`map.diagonal_cost: 1`) the fewest-moves path over the 8 moves, which is "
          "what that reward makes optimal; with `map.diagonal_cost: sqrt2` the octile length (the scenario's own).",
          "", "Per map and preset, over all its sampled scenarios and seeds:", "",
          table(summary_header, summary_rows, ["l", "r", "l", "l", "r", "l", "r", "r", "r", "r", "r", "r"]), "",
          "Per scenario:", "",
          table(header, rows, ["l", "r", "r", "l", "r", "l"] + ["r"] * 9), ""]
    return Section(name, title, "\n".join(md), tables={name: pd.DataFrame(records)})


def optimum_kind(runs: pd.DataFrame) -> pd.Series:
    """Which optimum each run is scored against (docs/readings.md §1, 8): fewest moves, or octile with diagonal_cost sqrt2."""
    moves = param(runs, "map.moves").astype(str)
    cost = param(runs, "map.diagonal_cost").fillna("1").astype(str)
    return pd.Series(np.where(moves == "8", np.where(cost == "sqrt2", "octile length", "fewest moves (8)"),
                              "fewest moves (4)"), index=runs.index)


