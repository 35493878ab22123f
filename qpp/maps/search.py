"""Optimal reference paths on a grid (docs/readings.md §1): BFS for 4 moves, octile A* for 8 moves, and the fewest-moves BFS
over all 8 moves (what an 8-move run scored in moves, ``map.diagonal_cost: "1"``, is measured against, docs/readings.md §8).

Every search reads the grid's successor table (`Grid.successors`, the one move rule) and the BFS searches are
`breadth_first`. The planners are deterministic: neighbours are expanded in action order (ACTIONS4 / ACTIONS8)
and A*'s queue ties are broken by insertion order, so the same grid always gives the same path.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from qpp.maps.grid import ACTIONS4, ACTIONS8, Grid, breadth_first

SQRT2 = math.sqrt(2.0)
"""Cost of a diagonal step."""


@dataclass(frozen=True)
class Route:
    """A path from start to goal and its size (what the planners return)."""

    path: tuple[tuple[int, int], ...]
    """Cells (row, col) from start to goal, both included."""
    steps: int
    """Number of moves: len(path) - 1."""
    length: float
    """Octile length (straight step 1, diagonal sqrt 2); equals steps for 4 moves."""
    expanded: int = field(default=0, compare=False)
    """States the search expanded (took from its queue and generated the moves of) before it took the goal: the
    planner's work, in node expansions (not part of a route's equality)."""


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


def _route(grid: Grid, parent: dict[int, int | None], goal: int, expanded: int) -> Route:
    states = [goal]
    while parent[states[-1]] is not None:
        states.append(parent[states[-1]])  # type: ignore[arg-type]
    path = [grid.cell(s) for s in reversed(states)]
    return Route(path=tuple(path), steps=len(path) - 1, length=path_length(path), expanded=expanded)


def _breadth_first(grid: Grid, moves: int) -> Route | None:
    goal = grid.index(grid.goal)
    parent = breadth_first(grid.successors_of(moves), grid.index(grid.start), goal)
    if goal not in parent:
        return None
    # the queue is first in, first out and `parent` is filled in the order states enter it: the states expanded
    # before the goal was taken are those before it in `parent`
    return _route(grid, parent, goal, list(parent).index(goal))


def bfs(grid: Grid) -> Route | None:
    """Shortest 4-connected path (unit steps) by breadth-first search; None if none."""
    return _breadth_first(grid, len(ACTIONS4))  # ACTIONS8 begins with ACTIONS4: indices 0..3 on any grid


def fewest_moves(grid: Grid) -> Route | None:
    """A path with the fewest moves over all of the grid's moves (8-connected without corner cutting on an
    8-move grid), by breadth-first search; None if none. Its octile length may exceed A*'s."""
    return _breadth_first(grid, grid.moves)


def astar_octile(grid: Grid) -> Route | None:
    """Shortest 8-connected path by A* with the octile heuristic; None if the goal is unreachable.

    Diagonals need both orthogonal neighbours free (no corner cutting), the move rule of `Grid.successors`
    and of the Moving AI benchmark. The octile distance is consistent, so the first expansion of the
    goal is optimal.
    """
    w = grid.W
    gr, gc = grid.goal

    def heuristic(s: int) -> float:
        r, c = divmod(s, w)
        dr, dc = abs(r - gr), abs(c - gc)
        return max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)

    table = grid.successors_of(8).tolist()
    costs = [SQRT2 if dr and dc else 1.0 for dr, dc in ACTIONS8]
    start, goal = grid.index(grid.start), grid.index(grid.goal)
    best = {start: 0.0}
    parent: dict[int, int | None] = {start: None}
    closed: set[int] = set()
    tie = 0
    heap = [(heuristic(start), tie, start)]
    while heap:
        _, _, s = heapq.heappop(heap)
        if s in closed:
            continue
        if s == goal:
            return _route(grid, parent, s, len(closed))
        closed.add(s)
        g = best[s]
        for nxt, cost in zip(table[s], costs):
            if nxt == s:  # the move rule keeps the agent in place: no move
                continue
            ng = g + cost
            if nxt not in closed and ng < best.get(nxt, math.inf) - 1e-12:
                best[nxt] = ng
                parent[nxt] = s
                tie += 1
                heapq.heappush(heap, (ng + heuristic(nxt), tie, nxt))
    return None


def shortest_path(grid: Grid) -> Route | None:
    """The optimal reference of docs/readings.md §1: `bfs` for a 4-move grid, `astar_octile` for 8 moves."""
    return bfs(grid) if grid.moves == 4 else astar_octile(grid)
