"""Switches T and PT: sub-targets from the share-set (paper 3.4, Eq. 2-3) and their potential field (4.2, Eq. 6-7).

T (docs/readings.md §4 T): from episode `start_episode` (10) on, after each episode, value(s) = (chains of the
share-set that contain s) / (chains in the share-set) (Eq. 2). A state other than start and goal with
value >= value_th is a sub-target. Entering a sub-target for the first time in an episode adds
basic_reward / d^(1/10) to that step's reward, d = distance from the sub-target to the goal (Eq. 3).

PT (docs/readings.md §4 PT): when a state becomes a sub-target for the first time, for every free cell s_x in the
rectangle with corners start and sub-target (inclusive) and every action a_x whose successor is strictly
closer to the sub-target than s_x: Q(s_x, a_x) += C_sc + p d(s_x, sub), p = -C_sc / D, D = d(start, sub)
(Eq. 6-7). Once per sub-target. With ``apf.metric: geodesic`` (beyond the paper) d(., sub) is the sub-target's own
shortest-path field on the map (`qpp.env.distances_by`), so "closer" means closer along the map; the Eq. 3
bonus keeps the straight-line distance to the goal. `Subtargets` (T) and `SubtargetField` (PT) are the
between-episode pieces (``qpp.learn.between``).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from qpp.env import distances_by
from qpp.tracking import schema as S


def find_subtargets(cfg, holding: np.ndarray, n_chains: int, start: int, goal: int, free: np.ndarray) -> np.ndarray:
    """Boolean mask of the current sub-targets (Eq. 2)."""
    if n_chains == 0:
        return np.zeros_like(free)
    value = holding / n_chains
    mask = (value >= cfg.value_th) & free
    mask[start] = False
    mask[goal] = False
    return mask


def bonus_table(cfg, mask: np.ndarray, dist_goal: np.ndarray) -> np.ndarray:
    """The Eq. 3 bonus of each sub-target state (0 elsewhere)."""
    bonus = np.zeros(mask.shape[0], dtype=np.float64)
    bonus[mask] = cfg.basic_reward / dist_goal[mask] ** 0.1
    return bonus


def subtarget_field(Q: np.ndarray, tables, sub: int, C_sc: float, metric: str = "euclidean") -> int:
    """Apply the Eq. 6-7 field of sub-target state `sub` to Q in place; returns the number of values changed."""
    grid = tables.grid
    (r0, c0), (r1, c1) = grid.start, grid.cell(sub)
    d_sub = distances_by(grid, (r1, c1), metric)
    D = d_sub[tables.start]
    if D <= 0.0:
        return 0
    p = -C_sc / D
    rows = np.arange(min(r0, r1), max(r0, r1) + 1)
    cols = np.arange(min(c0, c1), max(c0, c1) + 1)
    states = (rows[:, None] * grid.W + cols[None, :]).ravel()
    states = states[tables.free[states]]
    closer = d_sub[tables.next_state[states]] < d_sub[states][:, None]
    s, a = np.nonzero(closer)  # each (state, action) once: the same sums as one at a time
    Q[states[s], a] += C_sc + p * d_sub[states[s]]
    return int(s.size)


Bonus = namedtuple("Bonus", "on live table seen")
"""The kernels' Eq. 3 bonus: on (switch T), ``live[0]`` (some state is a sub-target now), ``table[s]`` (the
bonus of each state, 0 elsewhere) and ``seen[s]`` (entered in this episode); the loop sets `live` and `table`
after each episode (`set_bonus`)."""


def alloc(tables, algo, max_steps: int) -> Bonus:
    """Switch T's bonus state of the variant `algo`: no sub-target yet."""
    on = bool(algo.subtargets.enabled)
    n = tables.n_states if on else 0
    return Bonus(on, np.zeros(1, dtype=np.bool_), np.zeros(n, dtype=np.float64), np.zeros(n, dtype=np.bool_))


def set_bonus(b: Bonus, cfg, mask: np.ndarray, dist_goal: np.ndarray) -> None:
    """Make the sub-targets of `mask` pay their Eq. 3 bonus from the next episode on."""
    b.table[:] = bonus_table(cfg, mask, dist_goal)
    b.live[0] = mask.any()


@njit(cache=True)
def begin_episode(b):
    """Forget the sub-targets entered in the previous episode."""
    if b.live[0]:
        b.seen[:] = False


@njit(cache=True)
def paid(b, s2, r):
    """The step's reward r, plus the bonus of s2 when the step enters the sub-target s2 first in this episode."""
    if b.live[0] and b.table[s2] > 0.0 and not b.seen[s2]:
        b.seen[s2] = True
        return r + b.table[s2]
    return r


class Subtargets:
    """Switch T: from episode `start_episode` on, after each episode, the sub-targets of Eq. 2 from the share-set,
    whose Eq. 3 bonus the next episodes pay (`set_bonus`); records how many there are."""

    uses_share_set = True

    @classmethod
    def alloc(cls, tables, algo, max_steps: int) -> Subtargets | None:
        """The hook of the variant `algo` (its ``subtargets`` node), or None when T is off."""
        return cls(algo.subtargets) if algo.subtargets.enabled else None

    def __init__(self, cfg) -> None:
        self.cfg = cfg

    def after_episode(self, run) -> int:
        """Find the sub-targets, mark the new ones for PT (`run.new_subtargets`); no Q value changes: 0."""
        if run.e < self.cfg.start_episode:
            return 0
        t, store = run.tables, run.share.store
        mask = find_subtargets(self.cfg, store.holding, len(store), t.start, t.goal, t.free)
        set_bonus(run.pieces.subtargets, self.cfg, mask, t.dist_goal)
        run.new_subtargets = mask & ~run.subtargets
        run.subtargets |= mask
        run.record(S.SUBTARGETS, np.count_nonzero(mask))
        return 0


class SubtargetField:
    """Switch PT (with T): the Eq. 6-7 field of each new sub-target, once, after the episode that found it."""

    uses_share_set = False

    @classmethod
    def alloc(cls, tables, algo, max_steps: int) -> SubtargetField | None:
        """The hook of the variant `algo` (``subtargets.potential``; ``apf.C_sc`` and ``apf.metric``), or None."""
        on = algo.subtargets.enabled and algo.subtargets.potential
        return cls(float(algo.apf.C_sc), algo.apf.metric) if on else None

    def __init__(self, C_sc: float, metric: str) -> None:
        self.C_sc, self.metric = C_sc, metric

    def after_episode(self, run) -> int:
        """The Q values the new sub-targets' fields changed."""
        new, run.new_subtargets = run.new_subtargets, None
        if new is None:
            return 0
        return sum(subtarget_field(run.Q, run.tables, int(sub), self.C_sc, self.metric) for sub in np.flatnonzero(new))
