"""Optimal reference paths (SPEC 1): BFS for 4 moves, octile A* for 8 moves, and for 8 moves scored in
moves (``map.diagonal_cost: "1"``, SPEC 8) the fewest-moves BFS over all 8 moves; distance fields; value iteration.

The planners are deterministic: neighbours are expanded in action order (ACTIONS4 / ACTIONS8) and A*'s
queue ties are broken by insertion order, so the same grid always gives the same path.
`distance_field` is the shortest-path distance of every cell to one target (the geodesic metric of the
map-aware variants, issue 15); `value_iteration` solves the deterministic MDP of an environment's tables
exactly (issue 11: whether the optimum of a variant's reward and discount reaches the goal at all).
"""

from __future__ import annotations

import heapq
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from qpp.maps import ACTIONS4, ACTIONS8, Grid

__all__ = ["SQRT2", "TIE_TOL", "Plan", "ValueIteration", "astar_octile", "bfs", "distance_field", "fewest_moves",
           "path_length", "policy_path", "scored_plan", "shortest_path", "value_iteration"]

SQRT2 = math.sqrt(2.0)
"""Cost of a diagonal step."""


@dataclass(frozen=True)
class Plan:
    """A path from start to goal and its size."""

    path: tuple[tuple[int, int], ...]
    """Cells (row, col) from start to goal, both included."""
    steps: int
    """Number of moves: len(path) - 1."""
    length: float
    """Octile length (straight step 1, diagonal sqrt 2); equals steps for 4 moves."""


def path_length(path: Sequence[tuple[int, int]]) -> float:
    """Octile length of a cell path: 1 per straight step, sqrt 2 per diagonal step.

    A repeated cell (a collision that left the agent in place) adds 0; cells that are not
    neighbours raise ValueError. Straight and diagonal steps are counted first, so equal step
    counts give bit-identical lengths.
    """
    straight = diagonal = 0
    for (r0, c0), (r1, c1) in zip(path, path[1:]):
        dr, dc = abs(r1 - r0), abs(c1 - c0)
        if dr > 1 or dc > 1:
            raise ValueError(f"path jumps from {(r0, c0)} to {(r1, c1)}: not neighbouring cells")
        if dr and dc:
            diagonal += 1
        elif dr or dc:
            straight += 1
    return straight + diagonal * SQRT2


def _plan(parent: dict, goal: tuple[int, int]) -> Plan:
    path = [goal]
    while parent[path[-1]] is not None:
        path.append(parent[path[-1]])
    path.reverse()
    return Plan(path=tuple(path), steps=len(path) - 1, length=path_length(path))


def _breadth_first(grid: Grid, n_actions: int) -> Plan | None:
    parent: dict[tuple[int, int], tuple[int, int] | None] = {grid.start: None}
    queue = deque([grid.start])
    while queue:
        cell = queue.popleft()
        if cell == grid.goal:
            return _plan(parent, cell)
        for a in range(n_actions):
            nxt = grid.step(cell, a)
            if nxt not in parent:
                parent[nxt] = cell
                queue.append(nxt)
    return None


def bfs(grid: Grid) -> Plan | None:
    """Shortest 4-connected path (unit steps) by breadth-first search over `grid.step`; None if none."""
    return _breadth_first(grid, len(ACTIONS4))  # ACTIONS8 begins with ACTIONS4: indices 0..3 on any grid


def fewest_moves(grid: Grid) -> Plan | None:
    """A path with the fewest moves over all of the grid's moves (8-connected without corner cutting on an
    8-move grid: `grid.step`), by breadth-first search; None if none. Its octile length may exceed A*'s."""
    return _breadth_first(grid, len(grid.actions))


def astar_octile(grid: Grid) -> Plan | None:
    """Shortest 8-connected path by A* with the octile heuristic; None if the goal is unreachable.

    Diagonals need both orthogonal neighbours free (no corner cutting), the rule of `Grid.step` and
    of the Moving AI benchmark. The octile distance is consistent, so the first expansion of the
    goal is optimal.
    """
    free = (~grid.blocked).tolist()
    h, w = grid.H, grid.W
    gr, gc = grid.goal

    def heuristic(r: int, c: int) -> float:
        dr, dc = abs(r - gr), abs(c - gc)
        return max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)

    moves = [(dr, dc, SQRT2 if dr and dc else 1.0) for dr, dc in ACTIONS8]
    start = grid.start
    best = {start: 0.0}
    parent: dict[tuple[int, int], tuple[int, int] | None] = {start: None}
    closed: set[tuple[int, int]] = set()
    tie = 0
    heap = [(heuristic(*start), tie, start)]
    while heap:
        _, _, cell = heapq.heappop(heap)
        if cell in closed:
            continue
        if cell == grid.goal:
            return _plan(parent, cell)
        closed.add(cell)
        r, c = cell
        g = best[cell]
        for dr, dc, cost in moves:
            nr, nc = r + dr, c + dc
            if not (0 <= nr < h and 0 <= nc < w) or not free[nr][nc]:
                continue
            if dr and dc and not (free[nr][c] and free[r][nc]):
                continue
            nxt = (nr, nc)
            ng = g + cost
            if nxt not in closed and ng < best.get(nxt, math.inf) - 1e-12:
                best[nxt] = ng
                parent[nxt] = cell
                tie += 1
                heapq.heappush(heap, (ng + heuristic(nr, nc), tie, nxt))
    return None


def shortest_path(grid: Grid) -> Plan | None:
    """The optimal reference of SPEC 1: `bfs` for a 4-move grid, `astar_octile` for 8 moves."""
    return bfs(grid) if grid.moves == 4 else astar_octile(grid)


def octile_scored(grid: Grid) -> bool:
    """Whether runs on `grid` are scored by octile length (8 moves with ``map.diagonal_cost: sqrt2``), not moves."""
    return grid.moves == 8 and grid.diagonal_cost == "sqrt2"


def scored_plan(grid: Grid) -> Plan | None:
    """The optimum a run on `grid` is scored against (SPEC 8): `bfs` for 4 moves; for 8 moves `astar_octile`
    with ``diagonal_cost: sqrt2``, else `fewest_moves` (Eq. 11 charges every move the same)."""
    if grid.moves == 4:
        return bfs(grid)
    return astar_octile(grid) if octile_scored(grid) else fewest_moves(grid)


def distance_field(grid: Grid, target: tuple[int, int], diagonal_cost: float = 1.0) -> np.ndarray:
    """Shortest-path distance from every cell to `target` on the map, flattened to states (float64, (H*W,)).

    The map's own move set (`grid.moves`) and move rule (`Grid.step`: no corner cutting); a straight move
    costs 1 and a diagonal `diagonal_cost` (1: fewest moves; sqrt 2: octile length). Moves are symmetric
    (a diagonal needs the same two orthogonal cells free in both directions), so the search runs outward from
    the target (Dijkstra; BFS order when every cost is 1). Blocked cells, and free cells from which the
    target cannot be reached, are `inf`.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    blocked = np.asarray(grid.blocked, dtype=bool)
    h, w = blocked.shape
    rows, cols = np.indices((h, w))
    src, dst, cost = [], [], []
    for dr, dc in grid.actions:
        nr, nc = rows + dr, cols + dc
        ok = (0 <= nr) & (nr < h) & (0 <= nc) & (nc < w) & ~blocked
        nr_c, nc_c = np.clip(nr, 0, h - 1), np.clip(nc, 0, w - 1)
        ok &= ~blocked[nr_c, nc_c]
        if dr and dc:  # both orthogonal neighbours free (Grid.step's rule)
            ok &= ~blocked[nr_c, cols] & ~blocked[rows, nc_c]
        src.append((rows * w + cols)[ok])
        dst.append((nr_c * w + nc_c)[ok])
        cost.append(np.full(int(ok.sum()), float(diagonal_cost) if dr and dc else 1.0))
    graph = coo_matrix((np.concatenate(cost), (np.concatenate(dst), np.concatenate(src))), shape=(h * w, h * w))
    # edges reversed (dst -> src): the distances from the target on the reversed graph are those *to* it
    dist = dijkstra(graph.tocsr(), directed=True, indices=grid.index(target))
    dist = np.asarray(dist, dtype=np.float64)
    dist[blocked.ravel()] = np.inf
    return dist


TIE_TOL = 1e-9
"""Action values within this of the best count as tied in `value_iteration`'s greedy policy (lowest index wins),
so that rounding at the level of the iteration's tolerance cannot pick among equally good moves."""


class ValueIteration(NamedTuple):
    """The solution of an environment's deterministic MDP (`value_iteration`)."""

    values: np.ndarray
    """float64 (S,): optimal value V*(s) of every free state; 0 at the goal; NaN on blocked cells."""
    policy: np.ndarray
    """int64 (S,): greedy action (lowest index among the best, within TIE_TOL); -1 at the goal and blocked cells."""
    q: np.ndarray
    """float64 (S, A): r(s, a) + gamma(s') V*(s') (no bootstrap past the goal); NaN rows on blocked cells."""
    iterations: int
    """Sweeps until the largest change was <= tol."""


def value_iteration(tables, tol: float = 1e-12, max_iter: int = 100_000) -> ValueIteration:
    """V* and the greedy policy of the deterministic MDP given by `tables` (a qpp.env.EnvTables).

    The Bellman backup of the learners (SPEC 3, Eq. 9-10): Q(s, a) = r(s, a) + gamma(s') V(s'), s' =
    next_state[s, a], gamma per successor state, nothing past the goal (terminal, V = 0); V(s) = max_a Q(s, a),
    swept synchronously from V = 0 over the free states until the largest change is <= `tol`. When every
    |gamma| < 1 the backup is a contraction with factor g = max |gamma|, so the iteration stops and V is within
    g / (1 - g) * tol of its unique fixed point. gamma = 0 is allowed (the state sees only its next reward). A
    negative gamma (Eq. 10 unclipped) keeps the contraction but not monotonicity: the fixed point is then the
    values of the policy that is greedy on its own values, which is what the learners' max backup converges to.
    With some |gamma| >= 1 the iteration may diverge: after `max_iter` sweeps without reaching `tol` it raises
    ValueError (one line saying so) instead of returning values that are not a fixed point.
    """
    nxt = np.asarray(tables.next_state)
    reward = np.asarray(tables.reward, dtype=np.float64)
    gamma = np.asarray(tables.gamma, dtype=np.float64)
    goal = int(tables.goal)
    live = np.asarray(tables.free, dtype=bool).copy()
    live[goal] = False
    rows = np.flatnonzero(live)
    succ = nxt[rows]
    r = reward[rows]
    disc = np.where(succ == goal, 0.0, gamma[succ])  # no bootstrap past the goal
    V = np.zeros(nxt.shape[0], dtype=np.float64)
    converged, delta, it = False, math.inf, 0
    for it in range(1, max_iter + 1):
        new = (r + disc * V[succ]).max(axis=1, initial=-np.inf)
        delta = float(np.max(np.abs(new - V[rows]))) if rows.size else 0.0
        V[rows] = new
        if not math.isfinite(delta):
            break
        if delta <= tol:
            converged = True
            break
    if not converged:
        g = float(np.max(np.abs(gamma[np.asarray(tables.free, dtype=bool)]))) if rows.size else 0.0
        raise ValueError(f"value iteration did not converge in {max_iter} sweeps (last change {delta:.3g}, "
                         f"max |gamma| = {g:.3g}: with |gamma| >= 1 the backup is not a contraction)")
    q = np.full(nxt.shape, np.nan)
    q[rows] = r + disc * V[succ]
    policy = np.full(nxt.shape[0], -1, dtype=np.int64)
    if rows.size:
        best = q[rows].max(axis=1, keepdims=True)
        policy[rows] = np.argmax(q[rows] >= best - TIE_TOL, axis=1)  # first True: lowest index among the best
    V[~np.asarray(tables.free, dtype=bool)] = np.nan
    V[goal] = 0.0
    return ValueIteration(values=V, policy=policy, q=q, iterations=it)


def policy_path(tables, policy: np.ndarray) -> tuple[list[int], bool]:
    """The states visited by following `policy` from the start (start first), and whether it reaches the goal.

    Stops at the goal (True) or at the first revisited state (False; a collision is a revisit), like the
    greedy path of SPEC 2.
    """
    s, goal = int(tables.start), int(tables.goal)
    path, seen = [s], {s}
    while s != goal:
        a = int(policy[s])
        if a < 0:
            return path, False
        s = int(tables.next_state[s, a])
        if s in seen:
            return path, False
        path.append(s)
        seen.add(s)
    return path, True
