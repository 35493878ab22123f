"""SPEC 2 convergence, one kernel shared by every driver of the training loop.

After each episode the greedy path (lowest action index on ties) is taken from the start; a run has
converged at episode e* when the greedy paths after episodes e*, ..., e*+K-1 all reach the goal and are
identical (K = ``convergence.patience``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from qpp.learn.core import greedy_path

STREAK_START, STREAK, PREV_LEN, E_STAR = 0, 1, 2, 3


def new_state() -> np.ndarray:
    """Convergence state: [streak start, streak length, previous path length, e* (-1 until converged)]."""
    return np.array([0, 0, 0, -1], dtype=np.int64)


@njit(cache=True)
def after_episode(Q, next_state, start, goal, max_steps, path_buf, prev_path, conv, episode, patience):
    """Take the greedy path after `episode`, advance the streak; returns the greedy path length (-1 if it misses)."""
    n, ok = greedy_path(Q, next_state, start, goal, max_steps, path_buf)
    if ok:
        same = conv[STREAK] > 0 and conv[PREV_LEN] == n
        if same:
            for i in range(n):
                if prev_path[i] != path_buf[i]:
                    same = False
                    break
        if same:
            conv[STREAK] += 1
        else:
            conv[STREAK_START] = episode
            conv[STREAK] = 1
        prev_path[:n] = path_buf[:n]
        conv[PREV_LEN] = n
    else:
        conv[STREAK] = 0
        conv[PREV_LEN] = 0
    if conv[E_STAR] < 0 and conv[STREAK] >= patience:
        conv[E_STAR] = conv[STREAK_START]
    return n - 1 if ok else -1
