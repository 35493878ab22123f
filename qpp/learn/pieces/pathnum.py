"""Switch E: the path-number exploration rate (paper section 5.1, Algorithm 5.1, Eq. 8).

After each episode e, n = the number of distinct chains of the share-set that join the goal and the start
(we count the chains whose far end, their last element, is the start). Then epsilon of episode e + 1 is
    n < n_min:          epsilon += step_renew (n_min - n)
    n >= n_max:         epsilon -= step_renew e / f_e
    otherwise:          epsilon unchanged                      (epsilon.mid: hold, the default)
                        epsilon = initial / (e + 1)            (epsilon.mid: inverse)
clipped to [0, 1]. Readings (docs/readings.md §4 E, §8): the paper prints a plus in the second case while its text says
epsilon is reduced, more slowly for larger f_e; it gives no rule between n_min and n_max. ``mid: inverse``
reads it as "between the bounds epsilon follows the baseline's initial / episode schedule, which Eq. 8 then
adjusts": inside the band epsilon is the baseline's value for the next episode, and outside it Eq. 8's
steps move epsilon from wherever it is (n never decreases, since the share-set only grows, so a run passes
the bands in order: raised from `initial` while n < n_min, then initial / (e + 1), then lowered from there
once n >= n_max). ``epsilon.count: episodes`` counts instead of chains the goal-reaching episodes that added
at least one new start-goal chain to the share-set (one walk that revisits the start yields several).
The other schedules: 'inverse' (epsilon = initial / e, the paper's baseline) and 'constant'. `PathNumber` is
E's between-episode piece (``qpp.learn.between``).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

INVERSE = 0
CONSTANT = 1
PATHNUM = 2

Epsilon = namedtuple("Epsilon", "mode initial current")
"""The kernels' epsilon schedule: mode (INVERSE, CONSTANT or PATHNUM), epsilon of episode 1, and under
PATHNUM ``current[0]``, the epsilon of the next episode that the loop writes after each one (Eq. 8)."""


def mode_of(cfg) -> int:
    """Kernel code of the epsilon schedule."""
    return {"inverse": INVERSE, "constant": CONSTANT, "pathnum": PATHNUM}[cfg.schedule]


def alloc(tables, algo, max_steps: int) -> Epsilon:
    """The schedule of the variant `algo` (its ``epsilon`` node); Eq. 8 starts from ``initial``."""
    cfg = algo.epsilon
    return Epsilon(mode_of(cfg), float(cfg.initial), np.array([float(cfg.initial)]))


@njit(cache=True)
def scheduled(eps, episode):
    """Epsilon of `episode`: initial / episode, initial, or under 'pathnum' the one Eq. 8 set (``current[0]``)."""
    if eps.mode == INVERSE:
        return eps.initial / episode
    if eps.mode == CONSTANT:
        return eps.initial
    return eps.current[0]


def path_number_update(cfg, previous: float, n_paths: int, episode: int) -> float:
    """Eq. 8 after episode `episode` ended with n = `n_paths` (``epsilon.count``): epsilon of episode + 1."""
    eps = previous
    if n_paths < cfg.n_min:
        eps += cfg.step_renew * (cfg.n_min - n_paths)
    elif n_paths >= cfg.n_max:
        eps -= cfg.step_renew * episode / cfg.f_e
    elif cfg.mid == "inverse":
        eps = cfg.initial / (episode + 1)
    return min(1.0, max(0.0, eps))


def epsilon_for(cfg, episode: int, previous: float, n_paths: int, prev_episode: int) -> float:
    """Epsilon of `episode` (1-based) given the previous episode's epsilon and its path count."""
    if cfg.schedule == "pathnum":
        return path_number_update(cfg, previous, n_paths, prev_episode)
    return float(scheduled(Epsilon(mode_of(cfg), float(cfg.initial), np.array([float(previous)])), episode))


class PathNumber:
    """Switch E: after each episode e, Eq. 8 (`path_number_update`) sets the epsilon of episode e + 1 from n, the
    share-set's start-goal chains (``epsilon.count: chains``) or its contributing episodes (``episodes``)."""

    uses_share_set = True

    @classmethod
    def alloc(cls, tables, algo, max_steps: int) -> PathNumber | None:
        """The hook of the variant `algo` (its ``epsilon`` node), or None when E is off."""
        return cls(algo.epsilon) if algo.epsilon.schedule == "pathnum" else None

    def __init__(self, cfg) -> None:
        self.cfg = cfg

    def after_episode(self, run) -> int:
        """Set the next episode's epsilon (the kernels' ``current[0]``); no Q value changes: 0."""
        share = run.share
        n_paths = share.store.n_joining if self.cfg.count == "chains" else share.contributing
        current = run.pieces.pathnum.current
        current[0] = path_number_update(self.cfg, current[0], n_paths, run.e)
        return 0
