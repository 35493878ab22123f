"""Section "Figure 1": env1 and env2 with their obstacles, start and goal, the optimal path and one learned path.

The maps come from the runs: a learned greedy path from a run's ``config.yaml`` and ``q_table.npy`` artifacts;
without a readable Q table the map alone, from a run's config artifact or from its map params.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from qpp.report import figures
from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.md import esc
from qpp.report.runs import OUTCOME_CONVERGED, map_params
from qpp.tracking import schema

__all__ = ["maps_section"]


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


def _ranked(ctx: Context, name: str) -> pd.DataFrame:
    """The used runs on map `name`, the one to draw first: converged, of table2, of sspfq, then by seed."""
    runs = ctx.runs[ctx.runs["used"] & (ctx.runs["map"] == name)]
    rank = (runs["outcome"] != OUTCOME_CONVERGED).astype(int) * 4 + (runs["experiment"] != "table2").astype(int) * 2 \
        + (runs["preset"] != "sspfq").astype(int)
    return runs.assign(_r=rank, _s=pd.to_numeric(runs["seed"], errors="coerce")).sort_values(["_r", "_s"])


def _source(run: pd.Series) -> str:
    return f"{run['preset']} seed {run['seed']} ({run['experiment']}"


def _learned(ctx: Context, name: str) -> tuple[Any | None, list | None, str]:
    """(grid, learned path, label) from a FINISHED run on map `name` (table2's sspfq first)."""
    from omegaconf import OmegaConf

    from qpp.maps import load_map

    runs = ctx.runs[ctx.runs["used"] & (ctx.runs["map"] == name)]
    if runs.empty or ctx.store is None:
        return None, None, "no run on this map in the store" if ctx.store is not None else "no tracking store"
    for _, run in _ranked(ctx, name).head(5).iterrows():
        cfg_path = ctx.store.artifact(run["run_id"], schema.CONFIG_ARTIFACT)
        q_path = ctx.store.artifact(run["run_id"], schema.Q_TABLE_ARTIFACT)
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
        return grid, path, (f"learned: {_source(run)}{reached})")
    return None, None, f"no readable {schema.Q_TABLE_ARTIFACT} artifact"


def _run_map(ctx: Context, name: str) -> tuple[Any | None, str]:
    """(grid, where it came from) of map `name` rebuilt from a run: its config artifact, else its map params."""
    from omegaconf import OmegaConf

    from qpp.maps import load_map

    for _, run in _ranked(ctx, name).head(5).iterrows():
        cfg_path = ctx.store.artifact(run["run_id"], schema.CONFIG_ARTIFACT) if ctx.store is not None else None
        try:
            if cfg_path is not None:
                return load_map(OmegaConf.load(cfg_path).map), f"{schema.CONFIG_ARTIFACT} of {_source(run)})"
            cfg = map_params(run)
            if cfg is not None:
                return load_map(cfg), f"map params of {_source(run)})"
        except Exception:  # noqa: BLE001 - an unloadable config: try the next run
            continue
    return None, ""


def maps_section(ctx: Context, cmp: Comparison) -> Section:
    """Figure 1: the declared maps (env1 and env2) with obstacles, start, goal, the optimal path and one learned
    path."""
    from qpp.maps import shortest_path

    title = "Figure 1: the maps"
    skipped = ctx.unselected("maps", title, cmp.experiments)
    if skipped is not None:
        return skipped
    panels, lines = [], []
    for name in cmp.map or ("env1", "env2"):
        grid, path, label = _learned(ctx, name)
        if grid is None:
            grid, where = _run_map(ctx, name)
            if grid is None:
                lines.append(f"- {name}: {esc(label)}, and no run's config rebuilds the map; not drawn.")
                continue
            lines.append(f"- {name}: {esc(label)}; the map from the {esc(where)}, without a learned path.")
            paths = {}
        else:
            paths = {label: path}
            lines.append(f"- {name}: {esc(label)}, greedy path of its {schema.Q_TABLE_ARTIFACT} artifact.")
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
        md += ["Our own maps (docs/readings.md §7; the paper's are not in its text). env2 differs from env1 in two cells.", "",
               *lines, "", "![Figure 1: env1 and env2](figures/fig1_env1_env2.png)", ""]
    else:
        md += [*lines, ""]
    return Section("maps", title, "\n".join(md), figures=figs, status="ok" if panels else "partial")

