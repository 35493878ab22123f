"""Switch X (beyond the paper): a count-based exploration bonus (MBIE-EB; Strehl & Littman 2008, Eq. 3).

Each real step (s, a) -> (r, s') counts the visit, n(s, a) += 1, and the agent learns from
    r + beta / sqrt(n(s, a))
instead of r: pairs tried seldom look better than they are, and the optimism fades as 1 / sqrt(n), so a greedy
agent is drawn to the parts of the map it has not tried yet. The bonus is part of the step's reward wherever
that reward goes (the update, the episode's memory for backtracking and the chains, Dyna-Q's model, the
recorded return), like the sub-target bonus of Eq. 3; simulated steps (Dyna-2) earn none. Counts persist over
the run. ``algorithm.count_bonus.enabled: false`` (the default) leaves every reward as it is.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

CountBonus = namedtuple("CountBonus", "on beta counts")
"""The kernels' switch X: on, the gain beta and the visit counts n(s, a) (size 0 when off)."""


def alloc(tables, algo, max_steps: int) -> CountBonus:
    """Switch X of the variant `algo` (its ``count_bonus`` node): no pair visited yet."""
    cfg = algo.count_bonus
    shape = (tables.n_states, tables.n_actions) if cfg.enabled else (0, 0)
    return CountBonus(bool(cfg.enabled), float(cfg.beta), np.zeros(shape, dtype=np.int64))


@njit(cache=True)
def reward(cb, s, a, r):
    """The reward the agent learns from for the real step (s, a) with reward r: r + beta / sqrt(n(s, a))."""
    cb.counts[s, a] += 1
    return r + cb.beta / np.sqrt(cb.counts[s, a])
