"""Switch P: the potential-field initial Q table (paper section 4.1, Eq. 4-5).

    U(s) = C_sc - p_f d(s, goal)^m - rep(s),
    rep(s) = p_r (1/d_o - 1/d_0) if d_o <= d_0 else 0,
d_o = Euclidean distance from s to the nearest blocked cell (cells off the grid do not count). Reading (docs/readings.md
§4 P): the paper prints both terms with a plus sign; with its parameters that field would rise away from the
goal and toward obstacles, the opposite of the attraction and repulsion its text describes, so we subtract
them. ``per: state`` gives every action of s the value U(s) (the paper); ``per: successor`` gives Q(s, a)
the value U of the cell that a leads to. ``metric: geodesic`` (beyond the paper) measures d(s, goal)
in the attraction by the shortest path on the map instead of the straight line (`qpp.env.distances_by`);
the repulsion's d_o stays Euclidean (a clearance, not a route).
"""

from __future__ import annotations

import numpy as np

from qpp.env import distances_by


def obstacle_distance(blocked: np.ndarray) -> np.ndarray:
    """Distance of every cell centre to the nearest blocked cell (inf on a map without obstacles)."""
    from scipy.spatial import cKDTree

    obstacles = np.argwhere(blocked)
    rows, cols = np.indices(blocked.shape)
    cells = np.column_stack([rows.ravel(), cols.ravel()])
    if len(obstacles) == 0:
        return np.full(blocked.size, np.inf)
    dist, _ = cKDTree(obstacles).query(cells)
    return dist.astype(np.float64)


def potential(cfg, dist_goal: np.ndarray, dist_obstacle: np.ndarray) -> np.ndarray:
    """U(s) of Eq. 4-5 for every state (signs: docs/readings.md §4 P)."""
    attraction = cfg.p_f * dist_goal ** cfg.m
    near = (dist_obstacle <= cfg.d_0) & (dist_obstacle > 0)  # d_o = 0 only on blocked cells themselves
    rep = np.zeros_like(dist_obstacle, dtype=np.float64)
    rep[near] = cfg.p_r * (1.0 / dist_obstacle[near] - 1.0 / cfg.d_0)
    return cfg.C_sc - attraction - rep


def initial_q(cfg, tables) -> np.ndarray:
    """The initial Q table: U(s) for every action (per state) or U(successor) (per successor)."""
    grid = tables.grid
    d_goal = distances_by(grid, grid.goal, cfg.metric)
    u = potential(cfg, d_goal, obstacle_distance(np.asarray(grid.blocked)))
    u = np.where(tables.free, u, 0.0)  # blocked cells are never visited; keep their rows finite
    if cfg.per == "successor":
        q = u[tables.next_state]
    else:
        q = np.repeat(u[:, None], tables.n_actions, axis=1)
    return np.ascontiguousarray(q, dtype=np.float64)
