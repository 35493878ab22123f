"""Straightforward pure-Python references, for tests and the kernel benchmark: baseline Q-learning (docs/readings.md §3)
and the convergence criteria (docs/readings.md §2).

The Q-learning loop draws random numbers exactly as the kernels do, so on the same seed it reproduces
``train`` of the ``q`` preset bit for bit (episode steps and the Q table). It is deliberately plain Python
lists and floats: the benchmark measures the kernel against it. The convergence reference reads docs/readings.md §2 as
windows of K episodes, independently of the kernel's streak counters.
"""

from __future__ import annotations

import numpy as np


def q_learning_python(tables, seed: int, episodes: int, max_steps: int, alpha: float, eps_initial: float = 1.0):
    """Run `episodes` episodes of Q-learning with epsilon = eps_initial / episode; returns (Q, steps per episode)."""
    rng = np.random.default_rng(seed)
    rand = rng.random
    next_state = tables.next_state.tolist()
    reward = tables.reward.tolist()
    gamma = tables.gamma.tolist()
    n_actions = tables.n_actions
    goal, start = tables.goal, tables.start
    Q = [[0.0] * n_actions for _ in range(tables.n_states)]
    steps_per_episode = []
    for e in range(1, episodes + 1):
        eps = eps_initial / e
        s = start
        t = 0
        while t < max_steps:
            q = Q[s]
            u = rand()
            if u < eps:
                a = min(int(u / eps * n_actions), n_actions - 1)
            else:
                best = max(q)
                ties = [i for i in range(n_actions) if q[i] == best]
                a = ties[0] if len(ties) == 1 else ties[min(int(rand() * len(ties)), len(ties) - 1)]
            s2 = next_state[s][a]
            r = reward[s][a]
            target = r if s2 == goal else r + gamma[s2] * max(Q[s2])
            q[a] += alpha * (target - q[a])
            t += 1
            s = s2
            if s2 == goal:
                break
        steps_per_episode.append(t)
    return np.array(Q), steps_per_episode


def convergence_python(paths, patience: int, cost, optimal: float) -> dict[str, int | None]:
    """docs/readings.md §2's three criteria on recorded greedy paths, read as windows: e* of a criterion is the first
    episode e (from 1) such that the paths after episodes e..e+K-1 all reach the goal and have equal cost
    (`length`), are equal (`identical`), or all cost the optimum within 1e-6 (`optimal`); None if no window.

    `paths[i]` is (cells, reached) after episode i + 1; `cost(cells)` is the path's cost in the map's metric.
    """
    k = patience
    found: dict[str, int | None] = {"length": None, "identical": None, "optimal": None}
    for first in range(len(paths) - k + 1):
        window = paths[first:first + k]
        if not all(reached for _, reached in window):
            continue
        costs = [cost(cells) for cells, _ in window]
        tests = {
            "length": all(abs(c - costs[0]) <= 1e-9 for c in costs),
            "identical": all(list(cells) == list(window[0][0]) for cells, _ in window),
            "optimal": all(abs(c - optimal) <= 1e-6 for c in costs),
        }
        for name, holds in tests.items():
            if holds and found[name] is None:
                found[name] = first + 1
    return found
