"""Per-step primitives shared by every variant (numba): action selection, the update, the greedy path.

Every kernel that changes a Q value by a TD update (real steps, backtracking, the SQ update, Dyna-2's rollouts,
Dyna-Q's and prioritized sweeping's planning, Watkins's traces) takes the run's `Update` group and calls
`q_update` or `td_target` with it: a switch that changes the update adds its field to `Update` and its branch
here, and no kernel's signature changes. Both are compiled into their callers (``inline="always"``): a kernel
that reads an array out of a tuple it was passed pays a reference count update at every call otherwise.

Ties among equal Q values are broken uniformly at random with the run's generator when acting, and by the
lowest action index for the greedy path (docs/readings.md §1-2). Every random number is one ``rng.random()`` draw, so a
pure-Python loop that draws the same way reproduces a kernel run exactly (see ``qpp.learn.reference``).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

MAX = 0
"""`Update.kind` of Q-learning: the target bootstraps from max_a Q(s', a)."""
EXPECTED = 1
"""`Update.kind` of expected SARSA (switch Y): from the episode's epsilon-greedy policy's mean of Q(s', .)."""

Update = namedtuple("Update", "kind gamma goal lr eps")
"""The update every kernel applies: the target's kind (`MAX`), the discount gamma(s') of each successor state,
the terminal goal, and the episode's learning rate and epsilon (`for_episode`; 0 until then)."""


def alloc_update(tables, algo) -> Update:
    """The update of the variant `algo` on `tables` (the env's discount and goal)."""
    kind = EXPECTED if algo.expected_sarsa.enabled else MAX
    return Update(kind, tables.gamma, int(tables.goal), 0.0, 0.0)


@njit(cache=True)
def for_episode(u, lr, eps):
    """`u` with the episode's learning rate and epsilon."""
    return Update(u.kind, u.gamma, u.goal, lr, eps)


@njit(cache=True)
def max_q(Q, s):
    """max_a Q(s, a)."""
    best = Q[s, 0]
    for a in range(1, Q.shape[1]):
        if Q[s, a] > best:
            best = Q[s, a]
    return best


@njit(cache=True)
def expected_q(Q, s, eps):
    """sum_a pi(a|s) Q(s, a) for the epsilon-greedy policy the kernels act by (`epsilon_greedy`): each action
    eps / A, and the greedy mass 1 - eps shared by the tied greedy actions, all worth max_a Q(s, a)."""
    n_actions = Q.shape[1]
    total = 0.0
    best = Q[s, 0]
    for a in range(n_actions):
        total += Q[s, a]
        if Q[s, a] > best:
            best = Q[s, a]
    return eps * total / n_actions + (1.0 - eps) * best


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


@njit(cache=True, inline="always")
def td_target(Q, u, s2, r):
    """r + gamma(s2) max_a Q(s2, a), or under expected SARSA r + gamma(s2) sum_a pi(a|s2) Q(s2, a); no bootstrap
    past the goal (docs/readings.md §3)."""
    if s2 == u.goal:
        return r
    if u.kind == EXPECTED:
        return r + u.gamma[s2] * expected_q(Q, s2, u.eps)
    return r + u.gamma[s2] * max_q(Q, s2)


@njit(cache=True, inline="always")
def q_update(Q, u, s, a, s2, r):
    """Q(s, a) <- (1 - lr) Q(s, a) + lr target (`td_target`): the update of every variant."""
    Q[s, a] += u.lr * (td_target(Q, u, s2, r) - Q[s, a])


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
