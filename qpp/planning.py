"""Optimal reference paths (SPEC 1): BFS for 4 moves, octile A* for 8 moves, and for 8 moves scored in
moves (``map.diagonal_cost: "1"``, SPEC 8) the fewest-moves BFS over all 8 moves.

Both are deterministic: neighbours are expanded in action order (ACTIONS4 / ACTIONS8) and A*'s
queue ties are broken by insertion order, so the same grid always gives the same path.
"""

from __future__ import annotations

import heapq
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from qpp.maps import ACTIONS4, ACTIONS8, Grid

__all__ = ["SQRT2", "Plan", "astar_octile", "bfs", "fewest_moves", "path_length", "scored_plan", "shortest_path"]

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
