"""Per-step primitives shared by every variant (numba): action selection, the one-step update, the greedy path.

Ties among equal Q values are broken uniformly at random with the run's generator when acting, and by the
lowest action index for the greedy path (SPEC 1-2). Every random number is one ``rng.random()`` draw, so a
pure-Python loop that draws the same way reproduces a kernel run exactly (see ``qpp.learn.reference``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def max_q(Q, s):
    """max_a Q(s, a)."""
    best = Q[s, 0]
    for a in range(1, Q.shape[1]):
        if Q[s, a] > best:
            best = Q[s, a]
    return best


@njit(cache=True)
def epsilon_greedy(Q, s, eps, u):
    """Epsilon-greedy action from the uniform draw u, as (action, number of tied greedy actions).

    u < eps explores with action floor(u / eps * A) (uniform, since u / eps is uniform on [0, 1) given
    u < eps). Otherwise the greedy action; when k > 1 actions tie, the caller breaks the tie with one more
    draw: ``if ties > 1: a = break_tie(Q, s, rng.random())``. (The generator is not passed in: handing a
    Generator to a helper kernel costs more than the whole step.)
    """
    n_actions = Q.shape[1]
    if u < eps:
        return min(int(u / eps * n_actions), n_actions - 1), 1
    best = Q[s, 0]
    best_a = 0
    count = 1
    for a in range(1, n_actions):
        q = Q[s, a]
        if q > best:
            best = q
            best_a = a
            count = 1
        elif q == best:
            count += 1
    return best_a, count


@njit(cache=True)
def break_tie(Q, s, u):
    """The floor(u k)-th of the k actions that tie for max_a Q(s, a)."""
    n_actions = Q.shape[1]
    best = max_q(Q, s)
    count = 0
    for a in range(n_actions):
        if Q[s, a] == best:
            count += 1
    k = min(int(u * count), count - 1)
    for a in range(n_actions):
        if Q[s, a] == best:
            if k == 0:
                return a
            k -= 1
    return n_actions - 1


@njit(cache=True)
def td_target(Q, s2, r, gamma, goal):
    """r + gamma(s2) max_a Q(s2, a); no bootstrap past the goal (SPEC 3)."""
    if s2 == goal:
        return r
    return r + gamma[s2] * max_q(Q, s2)


@njit(cache=True)
def q_update(Q, s, a, s2, r, gamma, goal, lr):
    """Q(s, a) <- (1 - lr) Q(s, a) + lr (r + gamma max Q(s2, .)): the update of every variant."""
    Q[s, a] += lr * (td_target(Q, s2, r, gamma, goal) - Q[s, a])


@njit(cache=True)
def greedy_path(Q, next_state, start, goal, max_steps, out):
    """Follow argmax Q (lowest index on ties) from the start; stop at the goal, a revisited cell or max_steps.

    Writes the visited states into `out` (start first) and returns (number of states, reached goal).
    """
    n_states, n_actions = Q.shape
    seen = np.zeros(n_states, dtype=np.bool_)
    s = start
    n = 0
    out[n] = s
    n += 1
    seen[s] = True
    for _ in range(max_steps):
        if s == goal:
            return n, True
        best_a = 0
        best = Q[s, 0]
        for a in range(1, n_actions):
            if Q[s, a] > best:
                best = Q[s, a]
                best_a = a
        s = next_state[s, best_a]
        if seen[s]:
            return n, False
        seen[s] = True
        out[n] = s
        n += 1
    return n, s == goal
