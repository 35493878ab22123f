"""docs/readings.md §2 convergence: three criteria, one kernel shared by every driver of the training loop.

After each episode the greedy path (lowest action index on ties) is taken from the start, and each
criterion advances its own streak (K = ``convergence.patience``):

* ``length``: the greedy path reaches the goal with the same cost as the previous episode's;
* ``identical``: the greedy path reaches the goal and is the previous episode's path, cell for cell;
* ``optimal``: the greedy path reaches the goal and its cost is the planner's optimum (an oracle score:
  it never steers learning).

A greedy path that misses the goal breaks every streak; a goal-reaching path that differs from the
previous one (in cost, or in cells) starts a new streak of 1 at this episode. A criterion has converged at
e* when its streak that began at episode e* reaches K, i.e. after episodes e*, ..., e*+K-1; e* is then
fixed for the run.

The cost of a path is measured in the map's metric (``map.diagonal_cost``): ``METRIC_STEPS`` counts moves,
``METRIC_OCTILE`` counts a straight move 1 and a diagonal sqrt 2. Paths are compared by their counts of
straight and diagonal moves, which is exact (a + b sqrt 2 = c + d sqrt 2 only when a = c and b = d, sqrt 2
being irrational): two paths have equal length exactly when the counts say so, with no float tolerance.
Only the optimum may come from a file (a Moving AI scenario prints its length with 8 decimals), so the
``optimal`` criterion compares the float cost with it to within `OPTIMAL_TOL`.

Training stops (``convergence.stop: true``) when ``length`` and ``identical`` have both converged
(`stopped`); ``optimal`` is scored within that horizon.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from qpp.learn.core import greedy_path

CRITERIA = ("length", "identical", "optimal")
"""The criteria, in the order of their slots in the state array."""
LENGTH, IDENTICAL, OPTIMAL = 0, 1, 2

METRIC_STEPS, METRIC_OCTILE = 0, 1
"""Path cost: number of moves, or octile length (straight 1, diagonal sqrt 2)."""

OPTIMAL_TOL = 1e-6
"""A path is optimal when its cost is within this of the optimum (scenario files print 8 decimals)."""

SQRT2 = math.sqrt(2.0)

# state array: per criterion c, slots 3c..3c+2 = [streak start, streak length, e* (-1 until converged)];
# then the previous greedy path's number of states (0 after a miss) and its straight and diagonal moves
STREAK_START, STREAK, E_STAR = 0, 1, 2
PREV_N, PREV_STRAIGHT, PREV_DIAGONAL = 9, 10, 11


Judge = namedtuple("Judge", "patience stop width metric optimal path_buf prev_path state")
"""The kernels' convergence: K, the stop rule's switch, the path-cost arguments (grid width, metric, optimum),
the greedy path's buffer, the previous greedy path and the state array (`new_state`)."""


def alloc(patience: int, stop: bool, width: int, metric: int, optimal: float, path_len: int) -> Judge:
    """Convergence of a run whose greedy paths hold at most `path_len` states: no streaks yet."""
    return Judge(int(patience), bool(stop), int(width), int(metric), float(optimal),
                 np.zeros(path_len, dtype=np.int64), np.zeros(path_len, dtype=np.int64), new_state())


def new_state() -> np.ndarray:
    """A fresh convergence state (no streaks, no e*)."""
    conv = np.zeros(12, dtype=np.int64)
    for c in range(len(CRITERIA)):
        conv[3 * c + E_STAR] = -1
    return conv


def e_star(conv: np.ndarray, criterion: int) -> int | None:
    """e* of `criterion` (LENGTH, IDENTICAL or OPTIMAL), None while it has not converged."""
    value = int(conv[3 * criterion + E_STAR])
    return value if value >= 0 else None


@njit(cache=True)
def stopped(conv):
    """The stop rule of docs/readings.md §2: `length` and `identical` have both converged."""
    return conv[3 * LENGTH + E_STAR] >= 0 and conv[3 * IDENTICAL + E_STAR] >= 0


@njit(cache=True)
def path_moves(path, n, width):
    """(straight moves, diagonal moves) of the cell path path[:n] of distinct states on a grid `width` wide."""
    straight = 0
    diagonal = 0
    for i in range(1, n):
        a, b = path[i - 1], path[i]
        if a // width != b // width and a % width != b % width:
            diagonal += 1
        else:
            straight += 1
    return straight, diagonal


@njit(cache=True)
def path_cost(straight, diagonal, metric):
    """The cost of a path of `straight` + `diagonal` moves in `metric`."""
    if metric == METRIC_OCTILE:
        return straight + diagonal * SQRT2
    return float(straight + diagonal)


@njit(cache=True)
def _advance(conv, c, keeps, episode, patience):
    """One criterion's streak after an episode: `keeps` continues it (or starts one at this episode)."""
    base = 3 * c
    if keeps:
        if conv[base + STREAK] == 0:
            conv[base + STREAK_START] = episode
        conv[base + STREAK] += 1
    else:
        conv[base + STREAK] = 0
    if conv[base + E_STAR] < 0 and conv[base + STREAK] >= patience:
        conv[base + E_STAR] = conv[base + STREAK_START]


@njit(cache=True)
def observe(path, n, ok, prev_path, conv, episode, patience, width, metric, optimal):
    """Advance all three criteria with the greedy path path[:n] after `episode` (`ok`: it reaches the goal).

    Returns the path's cost in `metric` (NaN if it misses the goal). `prev_path` keeps the path for the next
    call.
    """
    if not ok:
        for c in range(3):
            _advance(conv, c, False, episode, patience)
        conv[PREV_N] = 0
        return np.nan
    straight, diagonal = path_moves(path, n, width)
    cost = path_cost(straight, diagonal, metric)
    had = conv[PREV_N] > 0
    if metric == METRIC_OCTILE:
        same_length = had and conv[PREV_STRAIGHT] == straight and conv[PREV_DIAGONAL] == diagonal
    else:
        same_length = had and conv[PREV_STRAIGHT] + conv[PREV_DIAGONAL] == straight + diagonal
    same_path = had and conv[PREV_N] == n
    if same_path:
        for i in range(n):
            if prev_path[i] != path[i]:
                same_path = False
                break
    # a goal-reaching path always keeps (or starts) a streak of length and identical: a different one starts anew
    if not same_length:
        conv[3 * LENGTH + STREAK] = 0
    if not same_path:
        conv[3 * IDENTICAL + STREAK] = 0
    _advance(conv, LENGTH, True, episode, patience)
    _advance(conv, IDENTICAL, True, episode, patience)
    _advance(conv, OPTIMAL, abs(cost - optimal) <= OPTIMAL_TOL, episode, patience)
    prev_path[:n] = path[:n]
    conv[PREV_N] = n
    conv[PREV_STRAIGHT] = straight
    conv[PREV_DIAGONAL] = diagonal
    return cost


@njit(cache=True)
def after_episode(Q, next_state, start, goal, max_steps, path_buf, prev_path, conv, episode, patience,
                  width, metric, optimal):
    """Take the greedy path after `episode` and advance every criterion; returns its cost (NaN if it misses)."""
    n, ok = greedy_path(Q, next_state, start, goal, max_steps, path_buf)
    return observe(path_buf, n, ok, prev_path, conv, episode, patience, width, metric, optimal)


@njit(cache=True)
def judge(cv, Q, next_state, start, goal, max_steps, episode):
    """`after_episode` with the run's convergence `cv`: the greedy path's cost after `episode` (NaN if it misses)."""
    return after_episode(Q, next_state, start, goal, max_steps, cv.path_buf, cv.prev_path, cv.state, episode,
                         cv.patience, cv.width, cv.metric, cv.optimal)
