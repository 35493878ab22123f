"""Switch E: the path-number exploration rate (paper section 5.1, Algorithm 5.1, Eq. 8).

After each episode e, n = the number of distinct chains of the share-set that join the goal and the start
(we count the chains whose far end, their last element, is the start). Then
    n < n_min:          epsilon += step_renew (n_min - n)
    n >= n_max:         epsilon -= step_renew e / f_e
    otherwise:          epsilon unchanged
clipped to [0, 1]. Readings (SPEC 4 E): the paper prints a plus in the second case while its text says
epsilon is reduced, more slowly for larger f_e; it gives no rule between n_min and n_max.
The other schedules: 'inverse' (epsilon = initial / e, the paper's baseline) and 'constant'.
"""

from __future__ import annotations


def initial_epsilon(cfg) -> float:
    """Epsilon of episode 1."""
    return float(cfg.initial)


def epsilon_for(cfg, episode: int, previous: float, n_paths: int, prev_episode: int) -> float:
    """Epsilon of `episode` (1-based), given the previous episode's epsilon and its path count.

    For 'pathnum' the update uses prev_episode = episode - 1, the episode that just ended.
    """
    if cfg.schedule == "constant":
        return float(cfg.initial)
    if cfg.schedule == "inverse":
        return float(cfg.initial) / episode
    eps = previous
    if n_paths < cfg.n_min:
        eps += cfg.step_renew * (cfg.n_min - n_paths)
    elif n_paths >= cfg.n_max:
        eps -= cfg.step_renew * prev_episode / cfg.f_e
    return min(1.0, max(0.0, eps))
