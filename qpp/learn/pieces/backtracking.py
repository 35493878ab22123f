"""Switch B: single-chain backtracking (paper section 2.1, Definition 2.1).

The memory M(t) = (s_t, a_t, r_t, lambda_t) holds the episode so far. After the one-step update of step t,
the sweep k = t-1, ..., 1 applies
    Q(s_k, a_k) <- (1 - lambda_k) Q(s_k, a_k) + lambda_k (r_k + gamma max_a Q(s_{k+1}, a)).
Our reading (docs/readings.md §4 B): the paper's max over a_t of Q(S_{k+1}, a_k) is the usual max over actions of the
successor. lambda is constant within an episode (Eq. 1 depends on the episode only), so the memory keeps
it implicitly. ``when: step`` sweeps after every step (the paper; O(T^2) an episode); ``when: episode``
sweeps once at the end of the episode.
"""

from __future__ import annotations

from collections import namedtuple

from numba import njit

from qpp.learn.core import q_update

OFF = 0
STEP = 1
EPISODE = 2

Backtrack = namedtuple("Backtrack", "every_step at_end")
"""The kernels' switch B: sweep after every step, or once at the end of the episode (neither: off); the memory
it sweeps is the episode's trajectory."""


def mode_of(cfg) -> int:
    """Kernel code of the backtracking config: 0 off, 1 every step, 2 once per episode."""
    if not cfg.enabled:
        return OFF
    return STEP if cfg.when == "step" else EPISODE


def alloc(tables, algo, max_steps: int) -> Backtrack:
    """Switch B of the variant `algo` (its ``backtrack`` node)."""
    mode = mode_of(algo.backtrack)
    return Backtrack(mode == STEP, mode == EPISODE)


@njit(cache=True)
def backtrack_sweep(Q, u, traj_s, traj_a, traj_r, last):
    """Sweep k = last-1 down to 0 over the memory with the update `u`; the successor of step k is traj_s[k+1].
    Returns updates."""
    for k in range(last - 1, -1, -1):
        q_update(Q, u, traj_s[k], traj_a[k], traj_s[k + 1], traj_r[k])
    return max(last, 0)

