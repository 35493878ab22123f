"""Classical baseline: Watkins's Q(lambda) with replacing traces (Sutton & Barto, 2nd ed., section 12.10).

After the step (S, A) -> (R, S'), the next action A' is chosen epsilon-greedily and A* = argmax Q(S', .)
(A* = A' when A' ties for the max). delta = R + gamma Q(S', A*) - Q(S, A) (R at the goal); the trace of
(S, A) is replaced by 1; every traced pair moves by lr * delta * e; then traces decay by gamma * lambda if
A' was greedy and are cut to zero otherwise. Live traces are kept in a list, so a step costs the number of
traced pairs, not the table size.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from qpp.learn.core import max_q

Traces = namedtuple("Traces", "on lam idx val pos count")
"""The kernels' Watkins's Q(lambda) (``traces.enabled``): lambda and the live traces (pairs idx[:count[0]] with
values val; pos[pair] = its place in the list, -1 when untraced)."""


def alloc(tables, algo, max_steps: int) -> Traces:
    """The traces of the variant `algo`, none live (arrays of size 0 when off)."""
    on = bool(algo.traces.enabled)
    n = tables.n_states * tables.n_actions if on else 0
    return Traces(on, float(algo.traces.lam), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.float64),
                  np.full(n, -1, dtype=np.int64), np.zeros(1, dtype=np.int64))


@njit(cache=True, inline="always")
def trace_step(Q, u, tr, s, a, s2, a2, r):
    """One Q(lambda) update of the traces `tr` with the update `u`'s discount and learning rate; returns the number
    of Q values changed."""
    tr_idx, tr_val, tr_pos, tr_count = tr.idx, tr.val, tr.pos, tr.count
    n_actions = Q.shape[1]
    if s2 == u.goal:  # Watkins's target is Q-learning's by definition (no update switch combines with traces)
        delta = r - Q[s, a]
        greedy = False
    else:
        best = max_q(Q, s2)
        delta = r + u.gamma[s2] * best - Q[s, a]
        greedy = Q[s2, a2] == best
    idx = s * n_actions + a
    if tr_pos[idx] < 0:
        tr_pos[idx] = tr_count[0]
        tr_idx[tr_count[0]] = idx
        tr_count[0] += 1
    tr_val[tr_pos[idx]] = 1.0
    count = tr_count[0]
    decay = u.gamma[s2] * tr.lam
    step = u.lr * delta
    for k in range(count):
        j = tr_idx[k]
        Q[j // n_actions, j % n_actions] += step * tr_val[k]
        tr_val[k] *= decay
    if not greedy:
        clear(tr_idx, tr_pos, tr_count)
    return count


@njit(cache=True)
def clear(tr_idx, tr_pos, tr_count):
    """Cut every trace (exploratory action, or a new episode)."""
    for k in range(tr_count[0]):
        tr_pos[tr_idx[k]] = -1
    tr_count[0] = 0

