"""Section "Scaling with map size": random maps of growing size (param ``map.random.size``); episodes,
environment steps, Q updates and train seconds against the number of free cells (metric ``free_cells`` if
logged, else size^2 - round(density size^2), the obstacle count `qpp.maps.random_map` draws), fitted power
laws on log-log axes, and the share-set growth of the chain presets.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from qpp.report import figures, stats
from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, fmt_int, table
from qpp.report.runs import OUTCOME_CONVERGED, metric, param
from qpp.report.summary import converged_text, seeds_text, variant_stats
from qpp.tracking import schema

__all__ = ["free_cells", "scaling_section"]

QUANTITIES = (("episodes", "episodes to convergence"), (schema.ENV_STEPS, "environment steps"),
              (schema.Q_UPDATES, "Q updates"), (schema.TRAIN_SECONDS, "train seconds"))
"""The scaling study's quantities (columns of the points frame) and their labels."""


def free_cells(runs: pd.DataFrame) -> pd.Series:
    """Free cells of each run's random map: metric free_cells, else size^2 - round(density size^2)."""
    logged = metric(runs, schema.FREE_CELLS)
    size = pd.to_numeric(param(runs, "map.random.size"), errors="coerce")
    density = pd.to_numeric(param(runs, "map.random.density"), errors="coerce")
    n = size * size
    blocked = np.minimum(np.round(density * n), n - 2)
    return logged.where(logged.notna(), n - blocked)


def _scaling_costs(runs: pd.DataFrame) -> list[str]:
    """Per preset and map size, over every run (censored ones too): what a run costs until it stops."""
    header = ["preset", "size", "free cells", "runs", OUTCOME_CONVERGED, "median episodes (converged)",
              "mean env steps", "mean Q updates", "mean train s", "max train s"]
    rows = []
    for (preset, size), part in runs.groupby(["preset", "size"], sort=True):
        conv = part[part["outcome"] == OUTCOME_CONVERGED]
        secs = metric(part, schema.TRAIN_SECONDS)
        rows.append([esc(preset), fmt_int(size), fmt_int(part[schema.FREE_CELLS].iloc[0]), str(len(part)),
                     f"{len(conv)}/{len(part)}", fmt(conv["episodes"].median(), 1) if len(conv) else "–",
                     fmt_int(round(metric(part, schema.ENV_STEPS).mean())),
                     fmt_int(round(metric(part, schema.Q_UPDATES).mean())),
                     fmt(secs.mean(), 2), fmt(secs.max(), 2)])
    return ["Cost per run until it stops, every run (censored ones included: a run stops at convergence, at "
            "train.max_episodes or at the step budget train.max_total_steps):", "",
            table(header, rows, ["l"] + ["r"] * 9), ""]


def scaling_section(ctx: Context, cmp: Comparison) -> Section:
    """Episodes, env steps, Q updates and train seconds against free cells, log-log slopes, share-set growth."""
    name = cmp.experiments[0]
    title = "Scaling with map size"
    gate = ctx.gate(name, title, [name])
    if gate is not None:
        return gate
    runs = ctx.experiment(name).copy()
    runs["size"] = pd.to_numeric(param(runs, "map.random.size"), errors="coerce")
    runs[schema.FREE_CELLS] = free_cells(runs)
    no_size = runs[schema.FREE_CELLS].isna()
    notes = []
    if no_size.any():
        notes.append(f"{int(no_size.sum())} runs without map.random.size or free_cells left out.")
    runs = runs[~no_size]
    conv = runs[runs["outcome"] == OUTCOME_CONVERGED]
    points = pd.DataFrame({
        "preset": conv["preset"], "size": conv["size"], schema.FREE_CELLS: conv[schema.FREE_CELLS],
        "episodes": conv["episodes"], schema.ENV_STEPS: metric(conv, schema.ENV_STEPS),
        schema.Q_UPDATES: metric(conv, schema.Q_UPDATES),
        schema.TRAIN_SECONDS: metric(conv, schema.TRAIN_SECONDS),
    })
    cens = runs[runs["outcome"] == "censored"]
    censored = pd.DataFrame({  # stopped at their cap: drawn hollow in the figure, outside the fits
        "preset": cens["preset"], "size": cens["size"], schema.FREE_CELLS: cens[schema.FREE_CELLS],
        "episodes": pd.to_numeric(cens["censor_at"], errors="coerce"), schema.ENV_STEPS: metric(cens, schema.ENV_STEPS),
        schema.Q_UPDATES: metric(cens, schema.Q_UPDATES), schema.TRAIN_SECONDS: metric(cens, schema.TRAIN_SECONDS),
    })
    fits, rows = [], []
    for preset in sorted(runs["preset"].unique()):
        part = runs[runs["preset"] == preset]
        pts = points[points["preset"] == preset]
        v = variant_stats(ctx, part, preset, name)
        cells = [esc(preset), converged_text(v),
                 ", ".join(fmt_int(s) for s in sorted(part["size"].dropna().unique()))]
        for col, _ in QUANTITIES:
            slope, intercept, k = stats.loglog_slope(pts[schema.FREE_CELLS], pts[col])
            fits.append({"preset": preset, "quantity": col, "slope": slope, "intercept": intercept, "points": k})
            cells.append(fmt(slope))
        rows.append(cells)
    fits_df = pd.DataFrame(fits, columns=["preset", "quantity", "slope", "intercept", "points"])
    header = ["preset", OUTCOME_CONVERGED, "sizes", *[f"slope: {label}" for _, label in QUANTITIES]]
    md = [f"## {title}", "",
          f"Experiment {name} ({seeds_text(runs)}): random square maps (param map.random.size). Each slope is the "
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
            found = ctx.store.many(part["run_id"], schema.TRAIN_PREFIX + schema.SHARE_SET_LENGTH)
            if found:
                curves.setdefault(preset, {})[int(size)] = found
        if curves:
            figs["scaling_share_set.png"] = figures.share_set(curves)
            md += ["![Share-set growth per episode](figures/scaling_share_set.png)", "",
                   "Share-set growth: train/share\\_set\\_length per episode (mean over the runs still training, "
                   "95% band), per map size, for the presets with the chain update.", ""]
    if notes:
        md += ["Notes: " + " ".join(notes), ""]
    return Section(name, title, "\n".join(md), figures=figs,
                   tables={name: points, "scaling_slopes": fits_df})
