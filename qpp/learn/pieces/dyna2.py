"""Switch D: the modified Dyna-2 with the known model (paper section 6, Algorithm 6.1).

The map is known, so the "virtual environment" is the real one's tables, and simulated experience updates
the one (permanent) Q table. Before each real action, Search(s) runs `rollouts` simulated rollouts of at
most `depth` steps from s, acting epsilon-greedily with the episode's epsilon, and applies the variant's
one-step update (its rewards, discount and learning rate). Our readings (docs/readings.md §4 D): the paper gives no
rollout count or depth (config keys, defaults ours); simulated steps earn no sub-target bonus (the bonus
belongs to real visits); simulated steps are counted as planning updates, never as episodes.
"""

from __future__ import annotations

from collections import namedtuple

from numba import njit

from qpp.learn.core import break_tie, epsilon_greedy, q_update

Dyna2 = namedtuple("Dyna2", "on rollouts depth")
"""The kernels' switch D: on (enabled, with at least one rollout), rollouts before each real action, and
their maximum depth."""


def alloc(tables, algo, max_steps: int) -> Dyna2:
    """Switch D of the variant `algo` (its ``dyna2`` node): the one place that reads ``dyna2.rollouts``."""
    cfg = algo.dyna2
    rollouts = int(cfg.rollouts)
    return Dyna2(bool(cfg.enabled) and rollouts > 0, rollouts, int(cfg.depth))


@njit(cache=True)
def search(Q, u, next_state, reward, s, rollouts, depth, rng):
    """Search(s) of Algorithm 6.1, acting with the episode's epsilon (``u.eps``) and learning with the update `u`;
    returns the number of simulated updates."""
    updates = 0
    eps = u.eps
    for _ in range(rollouts):
        x = s
        for _ in range(depth):
            b, ties = epsilon_greedy(Q, x, eps, rng.random())
            if ties > 1:
                b = break_tie(Q, x, rng.random())
            x2 = next_state[x, b]
            q_update(Q, u, x, b, x2, reward[x, b])
            updates += 1
            if x2 == u.goal:
                break
            x = x2
    return updates

