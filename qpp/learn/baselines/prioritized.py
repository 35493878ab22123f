"""Classical baseline: prioritized sweeping (Sutton & Barto, 2nd ed., section 8.4), deterministic model.

After each real step the model records Model(S, A) = (R, S'); the pair enters the queue with priority
P = |R + gamma max_a Q(S', a) - Q(S, A)| if P > theta. Then up to n times while the queue is not empty, the
top pair is updated from the model and every pair predicted to lead to its state is queued with its own
priority. As in the book, the real step itself updates Q only through the queue.

The queue is a binary max-heap with lazy deletion: ``queued[idx]`` holds the priority a pair is queued
with (0 when absent); a re-insert with a higher priority pushes a new entry and stale entries are skipped.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from qpp.learn.core import q_update, td_target

Sweeping = namedtuple("Sweeping", "on n theta m_next m_reward pred pred_count heap_p heap_i heap_size queued")
"""The kernels' prioritized sweeping (``model.kind: prioritized``): n updates a real step, the threshold theta,
the learned model, each state's predecessors and the queue (`make_queue`)."""


def alloc(tables, algo, max_steps: int) -> Sweeping:
    """Prioritized sweeping's model and queue of the variant `algo`, empty (arrays of size 0 when off)."""
    on = algo.model.kind == "prioritized"
    S, A = (tables.n_states, tables.n_actions) if on else (0, 0)
    return Sweeping(on, int(algo.model.n), float(algo.model.theta), np.full((S, A), -1, dtype=np.int64),
                    np.zeros((S, A), dtype=np.float64), np.zeros((S, 2 * A), dtype=np.int64),
                    np.zeros(S, dtype=np.int64), *make_queue(S * A))


@njit(cache=True)
def _sift_up(heap_p, heap_i, j):
    while j > 0:
        parent = (j - 1) // 2
        if heap_p[parent] >= heap_p[j]:
            break
        heap_p[parent], heap_p[j] = heap_p[j], heap_p[parent]
        heap_i[parent], heap_i[j] = heap_i[j], heap_i[parent]
        j = parent


@njit(cache=True)
def _sift_down(heap_p, heap_i, size, j):
    while True:
        left = 2 * j + 1
        if left >= size:
            break
        child = left
        if left + 1 < size and heap_p[left + 1] > heap_p[left]:
            child = left + 1
        if heap_p[j] >= heap_p[child]:
            break
        heap_p[child], heap_p[j] = heap_p[j], heap_p[child]
        heap_i[child], heap_i[j] = heap_i[j], heap_i[child]
        j = child


@njit(cache=True)
def push(heap_p, heap_i, heap_size, queued, idx, p):
    """Queue pair `idx` with priority p unless it is already queued at least as high."""
    if p <= queued[idx]:
        return
    if heap_size[0] == heap_p.shape[0]:  # compact: keep only the live entries
        size = 0
        for k in range(queued.shape[0]):
            if queued[k] > 0.0:
                heap_p[size] = queued[k]
                heap_i[size] = k
                _sift_up(heap_p, heap_i, size)
                size += 1
        heap_size[0] = size
    queued[idx] = p
    j = heap_size[0]
    heap_p[j] = p
    heap_i[j] = idx
    heap_size[0] = j + 1
    _sift_up(heap_p, heap_i, j)


@njit(cache=True)
def pop(heap_p, heap_i, heap_size, queued):
    """The live pair of highest priority, removed from the queue; -1 when the queue is empty."""
    while heap_size[0] > 0:
        p = heap_p[0]
        idx = heap_i[0]
        last = heap_size[0] - 1
        heap_p[0] = heap_p[last]
        heap_i[0] = heap_i[last]
        heap_size[0] = last
        _sift_down(heap_p, heap_i, last, 0)
        if queued[idx] == p:
            queued[idx] = 0.0
            return idx
    return -1


def make_queue(n_pairs: int):
    """Heap arrays with room for twice the pairs (compaction keeps at most n_pairs live entries)."""
    cap = 2 * n_pairs + 16
    return np.zeros(cap), np.zeros(cap, dtype=np.int64), np.zeros(1, dtype=np.int64), np.zeros(n_pairs)


@njit(cache=True)
def sweep(Q, u, sw, s, a):
    """Queue the real pair (s, a) of the model and queue `sw` (a `Sweeping`), then up to sw.n prioritized updates
    with the update `u`; returns the number done."""
    m_next, m_reward, pred, pred_count = sw.m_next, sw.m_reward, sw.pred, sw.pred_count
    heap_p, heap_i, heap_size, queued = sw.heap_p, sw.heap_i, sw.heap_size, sw.queued
    n, theta = sw.n, sw.theta
    n_actions = Q.shape[1]
    p = abs(td_target(Q, u, m_next[s, a], m_reward[s, a]) - Q[s, a])
    if p > theta:
        push(heap_p, heap_i, heap_size, queued, s * n_actions + a, p)
    done = 0
    for _ in range(n):
        idx = pop(heap_p, heap_i, heap_size, queued)
        if idx < 0:
            break
        x = idx // n_actions
        b = idx % n_actions
        q_update(Q, u, x, b, m_next[x, b], m_reward[x, b])
        done += 1
        for k in range(pred_count[x]):
            pidx = pred[x, k]
            ps = pidx // n_actions
            pa = pidx % n_actions
            pp = abs(td_target(Q, u, x, m_reward[ps, pa]) - Q[ps, pa])
            if pp > theta:
                push(heap_p, heap_i, heap_size, queued, pidx, pp)
    return done


@njit(cache=True)
def learn_predecessor(m_next, pred, pred_count, s, a, s2):
    """On first seeing (s, a) -> s2, record (s, a) as a predecessor of s2 (call before the model is set)."""
    if m_next[s, a] < 0:
        pred[s2, pred_count[s2]] = s * m_next.shape[1] + a
        pred_count[s2] += 1

