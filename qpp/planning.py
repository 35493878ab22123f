"""What a run is measured against, on top of the map package's searches (`qpp.maps.search`): the optimum a run
is scored against (docs/readings.md §8: `bfs` for 4 moves; for 8 moves octile A* with ``map.diagonal_cost: sqrt2``, else the
fewest moves) and the shortest-path distance field of a map (the geodesic metric of the map-aware variants)."""

from __future__ import annotations

import numpy as np

from qpp.maps import Grid, Route, astar_octile, bfs, fewest_moves

__all__ = ["distance_field", "octile_scored", "scored_plan"]


def octile_scored(grid: Grid) -> bool:
    """Whether runs on `grid` are scored by octile length (8 moves with ``map.diagonal_cost: sqrt2``), not moves."""
    return grid.moves == 8 and grid.diagonal_cost == "sqrt2"


def scored_plan(grid: Grid) -> Route | None:
    """The optimum a run on `grid` is scored against (docs/readings.md §8): `bfs` for 4 moves; for 8 moves `astar_octile`
    with ``diagonal_cost: sqrt2``, else `fewest_moves` (Eq. 11 charges every move the same)."""
    if grid.moves == 4:
        return bfs(grid)
    return astar_octile(grid) if octile_scored(grid) else fewest_moves(grid)


def distance_field(grid: Grid, target: tuple[int, int], diagonal_cost: float = 1.0) -> np.ndarray:
    """Shortest-path distance from every cell to `target` on the map, flattened to states (float64, (H*W,)).

    The map's own move set (`grid.moves`) and move rule (`Grid.successors`: no corner cutting); a straight move
    costs 1 and a diagonal `diagonal_cost` (1: fewest moves; sqrt 2: octile length). Moves are symmetric
    (a diagonal needs the same two orthogonal cells free in both directions), so the search runs outward from
    the target (Dijkstra; BFS order when every cost is 1). Blocked cells, and free cells from which the
    target cannot be reached, are `inf`.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    blocked = np.asarray(grid.blocked, dtype=bool).ravel()
    states = np.arange(grid.n_cells)
    src, dst, cost = [], [], []
    for a, (dr, dc) in enumerate(grid.actions):
        moved = ~blocked & (grid.successors[:, a] != states)  # a free cell's move that does not stay
        src.append(states[moved])
        dst.append(grid.successors[moved, a])
        cost.append(np.full(int(moved.sum()), float(diagonal_cost) if dr and dc else 1.0))
    n = grid.n_cells
    graph = coo_matrix((np.concatenate(cost), (np.concatenate(dst), np.concatenate(src))), shape=(n, n))
    # edges reversed (dst -> src): the distances from the target on the reversed graph are those *to* it
    dist = dijkstra(graph.tocsr(), directed=True, indices=grid.index(target))
    dist = np.asarray(dist, dtype=np.float64)
    dist[blocked] = np.inf
    return dist
