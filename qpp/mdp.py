"""The deterministic MDP of an environment's tables, solved exactly: does the optimum of a variant's
reward and discount reach the goal at all?

`value_iteration` solves the MDP of `qpp.env.build_env`'s tables; `policy_path` follows its optimal policy from
the start with the learners' own greedy path (`qpp.learn.core.greedy_path`); `solve` does both for a composed
config and sets the result beside the planner's optimum (``python -m pipelines.maps solve``). The policy is that of the
MDP, not of a learner: it shows what the reward and discount ask for.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from qpp.config import check_ranges
from qpp.env import build_env
from qpp.learn.core import greedy_path
from qpp.maps import load_map, path_length
from qpp.planning import octile_scored, scored_plan

__all__ = ["TIE_TOL", "ValueIteration", "any_optimal_reaches", "policy_path", "solve", "value_iteration"]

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

    The Bellman backup of the learners (docs/readings.md §3, Eq. 9-10): Q(s, a) = r(s, a) + gamma(s') V(s'), s' =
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
    greedy path of docs/readings.md §2: it is `greedy_path` over Q = the indicator of the policy's action (a state without
    an action, policy -1, stays in place: a revisit).
    """
    policy = np.asarray(policy)
    next_state = np.asarray(tables.next_state)
    n_states = next_state.shape[0]
    acts = policy >= 0
    q = np.zeros(next_state.shape, dtype=np.float64)
    q[np.flatnonzero(acts), policy[acts]] = 1.0
    moves = np.ascontiguousarray(np.where(acts[:, None], next_state, np.arange(n_states)[:, None]), dtype=np.int64)
    out = np.empty(n_states + 1, dtype=np.int64)
    n, reached = greedy_path(q, moves, int(tables.start), int(tables.goal), n_states, out)
    return [int(s) for s in out[:n]], bool(reached)


def any_optimal_reaches(tables, vi: ValueIteration) -> bool:
    """Does SOME optimal policy of `vi` reach the goal from the start, whatever it does on ties?

    An action is optimal in s when its value is within TIE_TOL of the best (`vi.q`); the goal is reachable from
    the start along optimal actions (breadth-first over those edges) exactly when some stationary optimal policy
    reaches it: a shortest such walk visits no state twice, so each of its states names one action. `policy_path`
    of `vi.policy` answers for one policy (lowest index on ties); this answers for all of them, so a miss of the
    lowest-index choice among exactly tied actions (gamma 0, equal distances) is not read as a miss of the
    reward and discount.
    """
    nxt = np.asarray(tables.next_state)
    goal, start = int(tables.goal), int(tables.start)
    q = np.asarray(vi.q)
    seen = np.zeros(nxt.shape[0], dtype=bool)
    seen[start] = True
    frontier = [start]
    while frontier:
        s = frontier.pop()
        if s == goal:
            return True
        row = q[s]
        if not np.isfinite(row).any():
            continue
        for s2 in nxt[s, row >= np.nanmax(row) - TIE_TOL]:
            if not seen[s2]:
                seen[s2] = True
                frontier.append(int(s2))
    return False


def solve(cfg) -> dict:
    """Solve the MDP of `cfg` (map and algorithm): the optimal policy's path and the planner's optimum."""
    check_ranges(cfg.algorithm)
    grid = load_map(cfg.map)
    tables = build_env(grid, cfg.algorithm)
    vi = value_iteration(tables)
    states, reached = policy_path(tables, vi.policy)
    cells = [grid.cell(s) for s in states]
    route = scored_plan(grid)  # the optimum runs are scored against (docs/readings.md §8: moves, or octile with sqrt2)
    if octile_scored(grid):
        optimal = float(grid.optimal_length) if grid.optimal_length else float(route.length)
        length = path_length(cells) if reached else math.nan
    else:
        optimal, length = float(route.steps), (float(len(cells) - 1) if reached else math.nan)
    return {
        "map": grid.name, "preset": str(cfg.algorithm.name), "moves": grid.moves, "reached": reached,
        "steps": len(cells) - 1, "length": length, "optimal_length": optimal, "optimal_steps": route.steps,
        "iterations": vi.iterations, "start_value": float(vi.values[tables.start]), "path": cells,
    }
