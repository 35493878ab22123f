"""Classical baseline: tabular Dyna-Q (Sutton & Barto, 2nd ed., section 8.2).

Unlike the paper's Dyna-2 (switch D), the model is learned: after each real step the deterministic model
records Model(s, a) = (r, s'), and n planning updates follow, each on a previously observed (s, a) drawn
uniformly at random, with the same one-step Q-learning update.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from qpp.learn.core import q_update

DynaQ = namedtuple("DynaQ", "on n m_next m_reward obs_list obs_count")
"""The kernels' Dyna-Q (``model.kind: dynaq``): n planning updates a real step, the learned model
(m_next[s, a] = -1 until observed, m_reward) and the observed pairs, in order of first observation."""


def alloc(tables, algo, max_steps: int) -> DynaQ:
    """Dyna-Q's model of the variant `algo`, empty (arrays of size 0 when off)."""
    on = algo.model.kind == "dynaq"
    S, A = (tables.n_states, tables.n_actions) if on else (0, 0)
    return DynaQ(on, int(algo.model.n), np.full((S, A), -1, dtype=np.int64), np.zeros((S, A), dtype=np.float64),
                 np.zeros(S * A, dtype=np.int64), np.zeros(1, dtype=np.int64))


@njit(cache=True)
def observe(m_next, m_reward, obs_list, obs_count, s, a, s2, r):
    """Model(s, a) <- (r, s2); remember first-seen pairs for uniform sampling."""
    if m_next[s, a] < 0:
        obs_list[obs_count[0]] = s * m_next.shape[1] + a
        obs_count[0] += 1
    m_next[s, a] = s2
    m_reward[s, a] = r


@njit(cache=True)
def plan(Q, u, m_next, m_reward, obs_list, obs_count, n, rng):
    """n planning updates (the update `u`) on uniformly sampled observed pairs; returns the number done."""
    count = obs_count[0]
    if count == 0:
        return 0
    n_actions = Q.shape[1]
    for _ in range(n):
        k = int(rng.random() * count)
        if k >= count:
            k = count - 1
        idx = obs_list[k]
        s = idx // n_actions
        a = idx % n_actions
        q_update(Q, u, s, a, m_next[s, a], m_reward[s, a])
    return n

