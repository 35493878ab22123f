"""Section "Scaling with map size": square maps of growing size (param ``map.random.size`` of ``map=random``, or
``map.size`` of a generated maze or rooms map, ``map.kind``); episodes, environment steps, all Q updates (real,
planning, chain) and train seconds against the number of free cells (metric ``free_cells`` if logged, else size^2 -
round(density size^2), the obstacle count `qpp.maps.random_map` draws), fitted power laws on log-log axes over the
converged runs, what stopped every censored run (its episode cap, step budget or update budget: the caps the map
scaled, ``train.episodes_per_cell`` and ``train.steps_per_cell_length``, are logged as metrics), updates per second
at each size, and the share-set growth of the chain presets.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from qpp.report import figures, stats
from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, fmt_int, table
from qpp.report.runs import OUTCOME_CONVERGED, metric, param, total_updates
from qpp.report.summary import converged_text, others_lines, seeds_text, variant_stats
from qpp.tracking import schema

__all__ = ["free_cells", "map_kind", "map_size", "scaling_section", "stopped_by"]

UPDATES = "updates"
"""The points frame's column of all Q updates: real, planning and chain (metrics q_updates + planning_updates)."""

QUANTITIES = (("episodes", "episodes to convergence"), (schema.ENV_STEPS, "environment steps"),
              (UPDATES, "Q updates (all)"), (schema.TRAIN_SECONDS, "train seconds"))
"""The scaling study's quantities (columns of the points frame) and their labels."""

STOPS = (("convergence", OUTCOME_CONVERGED), ("cap", "episode cap"), ("step-budget", "step budget"),
         ("update-budget", "update budget"), ("other", "other"))
"""What ended a run, as `stopped_by` names it, and how the cost table says it."""


def free_cells(runs: pd.DataFrame) -> pd.Series:
    """Free cells of each run's random map: metric free_cells, else size^2 - round(density size^2)."""
    logged = metric(runs, schema.FREE_CELLS)
    size = pd.to_numeric(param(runs, "map.random.size"), errors="coerce")
    density = pd.to_numeric(param(runs, "map.random.density"), errors="coerce")
    n = size * size
    blocked = np.minimum(np.round(density * n), n - 2)
    return logged.where(logged.notna(), n - blocked)


def map_size(runs: pd.DataFrame) -> pd.Series:
    """The side of each run's square map: ``map.random.size`` (map=random), else ``map.size`` (map=generated)."""
    random_size = pd.to_numeric(param(runs, "map.random.size"), errors="coerce")
    return random_size.where(random_size.notna(), pd.to_numeric(param(runs, "map.size"), errors="coerce"))


def map_kind(runs: pd.DataFrame) -> pd.Series:
    """``random`` for map=random, else the generated map's ``map.kind`` (maze, rooms, random)."""
    random_size = pd.to_numeric(param(runs, "map.random.size"), errors="coerce")
    kind = param(runs, "map.kind").astype(object)
    return pd.Series(np.where(random_size.notna(), "random", kind.where(kind.notna(), "random")), index=runs.index)


def _limit(runs: pd.DataFrame, logged: str, key: str) -> pd.Series:
    """A run's limit: its logged metric (a cap the map scaled), else the param `key` (NaN when unset)."""
    value = metric(runs, logged) if logged else pd.Series(np.nan, index=runs.index)
    return value.where(value.notna(), pd.to_numeric(param(runs, key), errors="coerce"))


def stopped_by(runs: pd.DataFrame) -> pd.Series:
    """What ended each run, a key of `STOPS`: ``convergence``, else the first limit it reached: ``cap`` (n_episodes
    at its episode cap), ``step-budget`` (env_steps at or past its step budget), ``update-budget`` (all Q updates at
    or past train.max_total_updates), else ``other``."""
    cap = _limit(runs, schema.EPISODE_CAP, "train.max_episodes")
    budget = _limit(runs, schema.STEP_BUDGET, "train.max_total_steps")
    updates_cap = _limit(runs, "", "train.max_total_updates")
    out = pd.Series("other", index=runs.index, dtype=object)
    out[(total_updates(runs) >= updates_cap).fillna(False)] = "update-budget"
    out[(metric(runs, schema.ENV_STEPS) >= budget).fillna(False)] = "step-budget"
    out[(metric(runs, schema.N_EPISODES) >= cap).fillna(False)] = "cap"
    out[runs["outcome"] == OUTCOME_CONVERGED] = "convergence"
    return out


def _budget_text(runs: pd.DataFrame) -> str:
    """The experiment's limits, as its params state them."""
    replaced = {"train.max_total_steps": "train.steps_per_cell_length", "train.max_episodes": "train.episodes_per_cell"}
    parts = []
    for key, text in (("train.episodes_per_cell", "an episode cap of ceil({} x free cells)"),
                      ("train.steps_per_cell_length",
                       "a step budget of ceil({} x free cells x the optimal path's moves) environment steps"),
                      ("train.max_total_updates", "at most {} Q updates (real, planning and chain together)"),
                      ("train.max_total_steps", "at most {} environment steps"),
                      ("train.max_episodes", "at most {} episodes")):
        if key in replaced and param(runs, replaced[key]).notna().all():
            continue  # every run's map-scaled limit replaces this fixed one
        values = sorted(set(param(runs, key).dropna().astype(str)))
        if values:
            parts.append(text.format(" or ".join(values)))
    return "Limits of a run: " + "; ".join(parts) + "." if parts else ""


def _rate_text(rate: float) -> str:
    """Updates per second: ``12.3 M`` from a million on, else the whole number; ``–`` when unknown."""
    if not np.isfinite(rate):
        return "–"
    return f"{rate / 1e6:.1f} M" if rate >= 1e6 else fmt_int(round(rate))


def _scaling_costs(runs: pd.DataFrame) -> list[str]:
    """Per preset and map size, over every run (censored ones too): what a run costs until it stops, and what
    stopped it."""
    header = ["preset", "size", "free cells", "runs", OUTCOME_CONVERGED, "median episodes (converged)",
              "stopped by", "mean env steps", "mean Q updates (all)", "mean train s", "max train s",
              "updates / s"]
    rows = []
    for (preset, size), part in runs.groupby(["preset", "size"], sort=True):
        conv = part[part["outcome"] == OUTCOME_CONVERGED]
        secs = metric(part, schema.TRAIN_SECONDS)
        updates = total_updates(part)
        stops = part["stopped_by"].value_counts()
        stop_text = ", ".join(f"{label} {int(stops[key])}" for key, label in STOPS if key in stops)
        rate = updates.sum() / secs.sum() if secs.sum() > 0 else np.nan
        rows.append([esc(preset), fmt_int(size), fmt_int(part[schema.FREE_CELLS].iloc[0]), str(len(part)),
                     f"{len(conv)}/{len(part)}", fmt(conv["episodes"].median(), 1) if len(conv) else "–",
                     stop_text, fmt_int(round(metric(part, schema.ENV_STEPS).mean())),
                     fmt_int(round(updates.mean())), fmt(secs.mean(), 2), fmt(secs.max(), 2),
                     _rate_text(rate)])
    return ["Cost per run until it stops, every run (censored ones included), and what stopped it: convergence, "
            "the episode cap, the step budget or the update budget. Updates per second: all Q updates over all "
            "train seconds of the row's runs. A preset whose runs stop at a limit at some size did not converge "
            "there within it; the section \"Where the paper's design breaks\" says, per map, whether the optimal "
            "policy of sspfq's reward and discount reaches the goal at all (value iteration).", "",
            table(header, rows, ["l"] + ["r"] * 5 + ["l"] + ["r"] * 5), ""]


def scaling_section(ctx: Context, cmp: Comparison) -> Section:
    """Episodes, env steps, Q updates and train seconds against free cells, log-log slopes, what stopped each
    run, and share-set growth; per map kind when the experiment has several (random, maze, rooms)."""
    name = cmp.experiments[0]
    title = cmp.title or "Scaling with map size"
    gate = ctx.gate(name, title, [name])
    if gate is not None:
        return gate
    runs = ctx.experiment(name).copy()
    refusals = ctx.selection.refusals if ctx.selection is not None else {}
    notes = [f"**Refused:** {esc(line)}." for (e, _), line in refusals.items() if e == name]
    runs["size"] = map_size(runs)
    runs[schema.FREE_CELLS] = free_cells(runs)
    no_size = runs[schema.FREE_CELLS].isna() | runs["size"].isna()
    if no_size.any():
        notes.append(f"{int(no_size.sum())} runs without map.random.size, map.size or free_cells left out.")
    runs = runs[~no_size].copy()
    kinds = map_kind(runs)
    if kinds.nunique() > 1:  # one curve per preset and map kind
        runs["preset"] = runs["preset"].astype(str) + " · " + kinds
    runs["stopped_by"] = stopped_by(runs)
    runs[UPDATES] = total_updates(runs)

    def frame(part: pd.DataFrame, episodes: pd.Series) -> pd.DataFrame:
        return pd.DataFrame({"preset": part["preset"], "size": part["size"], schema.FREE_CELLS: part[schema.FREE_CELLS],
                             "episodes": episodes, schema.ENV_STEPS: metric(part, schema.ENV_STEPS),
                             UPDATES: part[UPDATES], schema.TRAIN_SECONDS: metric(part, schema.TRAIN_SECONDS)})

    conv = runs[runs["outcome"] == OUTCOME_CONVERGED]
    points = frame(conv, conv["episodes"])
    cens = runs[runs["outcome"] == "censored"]
    censored = frame(cens, pd.to_numeric(cens["censor_at"], errors="coerce"))  # hollow in the figure, not fitted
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
    kinds_text = ", ".join(sorted(set(kinds)))
    md = [f"## {title}", "",
          f"Experiment {name} ({seeds_text(runs)}): square maps of growing size (map kinds: {kinds_text}). Each slope "
          "is the least-squares fit of log10(quantity) on log10(free cells) over the converged runs (numpy polyfit); "
          "a slope of 1 means linear growth in the number of free cells.", ""]
    budget = _budget_text(runs)
    if budget:
        md += [budget, ""]
    md += [table(header, rows, ["l", "l", "l"] + ["r"] * len(QUANTITIES)), ""]
    md += _scaling_costs(runs)
    figs = {}
    if not points.empty or not censored.empty:
        figs[f"{name}.png"] = figures.scaling(points, fits_df, QUANTITIES, censored=censored)
        md += [f"![Scaling: quantities against free cells, log-log](figures/{name}.png)", ""]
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
            figs[f"{name}_share_set.png"] = figures.share_set(curves)
            md += [f"![Share-set growth per episode](figures/{name}_share_set.png)", "",
                   "Share-set growth: train/share\\_set\\_length per episode (mean over the runs still training, "
                   "95% band), per map size, for the presets with the chain update.", ""]
    md += others_lines(ctx, name, what="the scaling tables")
    if notes:
        md += ["Notes: " + " ".join(notes), ""]
    return Section(name, title, "\n".join(md), figures=figs,
                   tables={name: points, f"{name}_slopes": fits_df})
