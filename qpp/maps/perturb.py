"""Seeded perturbations of a map: ``cells`` cells flipped (free <-> blocked, never start or goal), redrawn until
the start still reaches the goal and the planner's optimal path changes (`PERTURB_RULE`): a family of env2
(``map=env1_perturbed``).

Deterministic: the same arguments give the same cells, bit for bit (draw t uses ``default_rng([seed, t])``).
"""

from __future__ import annotations

import numpy as np

from qpp.maps.grid import Grid, MapError, reachable
from qpp.maps.search import shortest_path

PERTURB_TRIES = 10_000
"""Draws `perturb` makes before giving up (env1 needs a few dozen at most)."""

PERTURB_RULE = (
    "a draw is kept when the start still reaches the goal and the optimal path changes: the base map's "
    "planner path (BFS, or octile A* with 8 moves) crosses a newly blocked cell, or the optimal length differs"
)
"""The acceptance rule of `perturb`, in words (logged with every perturbed map)."""


def perturb(grid: Grid, seed: int, cells: int = 2) -> Grid:
    """`grid` with `cells` distinct cells flipped (blocked <-> free; never start or goal), by PERTURB_RULE.

    Draw t uses ``default_rng([seed, t])``: `cells` distinct cells among all cells but start and goal. The
    first draw that keeps the start-goal reachability and changes the optimal path is returned; its
    ``meta`` holds ``perturb.changed`` ("r,c:+" opened, "r,c:-" blocked), ``perturb.blocks_route``
    (every optimal route of `grid` crosses a newly blocked cell, so an agent that learnt any of them must
    change its route), ``perturb.base_length``, ``perturb.length`` and ``perturb.draws``.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise MapError(f"map.perturb.seed: must be an integer >= 0, got {seed!r}")
    others = grid.n_cells - 2
    if isinstance(cells, bool) or not isinstance(cells, (int, np.integer)) or not 1 <= cells <= others:
        raise MapError(f"map.perturb.cells: must be an integer in 1..{others} for {grid.name}, got {cells!r}")
    base = shortest_path(grid)
    assert base is not None  # a Grid is always solvable
    keep = np.array([i for i in range(grid.n_cells) if i not in (grid.index(grid.start), grid.index(grid.goal))])
    base_cells = set(base.path)
    for t in range(PERTURB_TRIES):
        rng = np.random.default_rng([int(seed), t])
        flip = np.sort(rng.choice(keep, size=int(cells), replace=False))
        blocked = grid.blocked.copy().reshape(-1)
        blocked[flip] = ~blocked[flip]
        blocked = blocked.reshape(grid.blocked.shape)
        if not reachable(blocked, grid.start, grid.goal):
            continue
        changed = [grid.cell(i) for i in flip.tolist()]
        new = Grid(name=grid.name, blocked=blocked, start=grid.start, goal=grid.goal, moves=grid.moves,
                   source=grid.source)
        plan = shortest_path(new)
        crosses = any(blocked[c] for c in changed if c in base_cells)
        if not crosses and abs(plan.length - base.length) < 1e-9:
            continue
        # every optimal route of the base map is blocked iff, without the opened cells, the best is longer
        closed_only = blocked | grid.blocked
        rest = (Grid(name=grid.name, blocked=closed_only, start=grid.start, goal=grid.goal, moves=grid.moves,
                     source=grid.source) if reachable(closed_only, grid.start, grid.goal) else None)
        blocks_route = rest is None or shortest_path(rest).length > base.length + 1e-9
        meta = {
            "perturb.changed": ";".join(f"{r},{c}:{'-' if blocked[r, c] else '+'}" for r, c in changed),
            "perturb.blocks_route": bool(blocks_route),
            "perturb.base_length": float(base.length),
            "perturb.length": float(plan.length),
            "perturb.draws": t + 1,
        }
        return Grid(name=f"{grid.name}-c{cells}-s{seed}", blocked=blocked, start=grid.start, goal=grid.goal,
                    moves=grid.moves, source=f"{grid.source} perturbed (map.perturb.seed={seed}, cells={cells})",
                    meta={**grid.meta, **meta})
    raise MapError(f"{grid.name}: map.perturb.seed={seed} cells={cells}: no draw in {PERTURB_TRIES} keeps the goal "
                   "reachable and changes the optimal path")
