"""The controls of a comparison across information classes (docs/fair-comparisons.md): what the information a
method is told gives before any learning, measured with the project's own planners.

* `planner_control`: the planner itself as a method: 0 episodes, 0 environment steps and 0 Q updates; its work is
  the node expansions of the search a run is scored against (`qpp.planning.scored_plan`: BFS for 4 moves, the
  fewest-moves BFS or octile A* for 8) and that search's wall time;
* `field_control`: what an oracle-informed preset is given before its first episode, the shortest-path distance
  field to the goal (`qpp.planning.distance_field`): every state it settles, and its wall time;
* `greedy_on_reward`: acting on the immediate reward alone (the action of highest r(s, a) in every state, lowest
  index on ties, no learning): whether that reaches the goal on an optimal path from the start, and from what
  share of the free states from which the goal can be reached.

The one-step memoriser (the oracle's reward with gamma 0 and alpha 1) is a preset, ``memoriser_geo``: it learns,
so it is run, not computed.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from qpp.maps import Grid
from qpp.planning import distance_field, octile_scored, scored_plan

__all__ = ["CONTROL_PRESETS", "GreedyReward", "PlannerCost", "field_control", "greedy_on_reward", "planner_control"]

CONTROL_PRESETS = ("memoriser_geo",)
"""Presets that are controls, not methods: run beside the oracle-informed methods, never ranked with them."""

TOL = 1e-9
"""Two path costs closer than this are equal (octile costs are sums of 1 and sqrt 2)."""


@dataclass(frozen=True)
class PlannerCost:
    """A search's work: what the planner spends instead of episodes."""

    expansions: int
    """States expanded (`qpp.maps.Route.expanded`; for a distance field every state it settled)."""
    seconds: float
    """The fastest of the timed calls (wall time, seconds)."""
    length: float
    """Cost of the route found, in the map's scored metric (moves; octile length with ``diagonal_cost: sqrt2``);
    for a distance field, the start's distance."""


def _fastest(call, repeats: int) -> tuple[object, float]:
    best, out = float("inf"), None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        out = call()
        best = min(best, time.perf_counter() - t0)
    return out, best


def planner_control(grid: Grid, repeats: int = 5) -> PlannerCost:
    """The planner as a method on `grid`: the scored search's expansions, its fastest of `repeats` wall times and
    the optimum it finds. ValueError when the goal cannot be reached."""
    route, seconds = _fastest(lambda: scored_plan(grid), repeats)
    if route is None:
        raise ValueError(f"map {grid.name}: the goal cannot be reached from the start")
    length = route.length if octile_scored(grid) else float(route.steps)
    return PlannerCost(expansions=route.expanded, seconds=seconds, length=length)


def _field(grid: Grid) -> np.ndarray:
    return distance_field(grid, grid.goal, diagonal_cost=float(np.sqrt(2.0)) if octile_scored(grid) else 1.0)


def field_control(grid: Grid, repeats: int = 5) -> PlannerCost:
    """The oracle's information on `grid`: the distance field to the goal in the scored metric, its settled states
    (every state from which the goal can be reached), fastest of `repeats` wall times, and the start's distance."""
    dist, seconds = _fastest(lambda: _field(grid), repeats)
    finite = np.isfinite(dist)
    return PlannerCost(expansions=int(finite.sum()), seconds=seconds, length=float(dist[grid.index(grid.start)]))


@dataclass(frozen=True)
class GreedyReward:
    """Acting on the immediate reward alone, on one map."""

    from_start: bool
    """The greedy walk from the start reaches the goal on an optimal path."""
    start_length: float
    """Cost of that walk (nan when it never reaches the goal)."""
    optimal_states: int
    """Free states from which the greedy walk reaches the goal on an optimal path (the goal excluded)."""
    states: int
    """Free states from which the goal can be reached (the goal excluded)."""

    @property
    def share(self) -> float:
        """optimal_states / states."""
        return self.optimal_states / self.states if self.states else float("nan")


def greedy_on_reward(tables) -> GreedyReward:
    """Follow argmax_a r(s, a) (lowest action index on ties) from every free state of `tables` (``qpp.env``'s
    EnvTables) until the goal or a state seen before; count the walks that reach the goal at the cost of the
    shortest path (the scored metric of the tables' grid)."""
    grid = tables.grid
    dist = _field(grid)
    step_cost = np.array([np.sqrt(2.0) if dr and dc else 1.0 for dr, dc in grid.actions]) if octile_scored(grid) \
        else np.ones(len(grid.actions))
    best = np.argmax(tables.reward, axis=1)  # argmax returns the first of equal values: the lowest index
    goal = int(tables.goal)
    cost = np.full(tables.n_states, np.nan)
    cost[goal] = 0.0
    for s0 in np.flatnonzero(tables.free & np.isfinite(dist)):
        walk, seen, s, total = [], set(), int(s0), 0.0
        while np.isnan(cost[s]) and s not in seen:
            seen.add(s)
            walk.append((s, total))
            a = int(best[s])
            nxt = int(tables.next_state[s, a])
            total += step_cost[a] if nxt != s else 0.0
            s = nxt
        end = cost[s] if s not in seen else np.inf  # a loop: none of the walk's states gets there
        for state, before in walk:
            cost[state] = total - before + end
    reachable = tables.free & np.isfinite(dist)
    reachable[goal] = False
    optimal = reachable & (np.abs(cost - dist) <= TOL)
    start = int(tables.start)
    return GreedyReward(from_start=bool(optimal[start]), start_length=float(cost[start]) if np.isfinite(cost[start])
                        else float("nan"), optimal_states=int(optimal.sum()), states=int(reachable.sum()))
