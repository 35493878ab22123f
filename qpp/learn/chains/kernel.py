"""Switch C's hot path: the single-chain set of one episode (paper 3.1) as a numba kernel on int states.

The training loop calls `episode_chains` on an episode's trajectory; `chain_set` computes exactly what :func:`qpp.learn.chains.reference.single_chain_set` computes (the readings and the fix
to case iii documented there; tests compare the two on random and adversarial trajectories), for states
that are non-negative ints, as int32 arrays instead of tuples. The pure-Python builder stays the
reference; it spent ~3 us a state in per-element heap and list work (half of an sspfq run on env1). Measured
on 5000-step random walks on a 20 x 20 grid: this kernel 0.4 us a state, `chain_set` with its Python
wrapper 0.8 us; sspfq on env1 went from 0.29 s to 0.16 s a run, with bit-identical results.

Layout inside the kernel: chains other than the current one live in one growing buffer (`buf`,
`start[c]`, `length[c]`); the current chain, the only one that grows, has an array of its own and is copied
into the buffer when case i replaces it. (The current chain is never the one case iii truncates: a state
on it has a subscript below k.) Each state has a binary min-heap of keys ``subscript << 32 | chain rank``
(a segment of one pool array) with lazy deletion: an entry is live iff its subscript is within its chain's
length, as in the builder.

The copy that case i makes of l^m's prefix gets no keys: at each of its subscripts p the state's key is never
the smallest live one. While the chain it copies (or, for a copy of a copy, the chain first holding the state
there) keeps p, that chain's key has the same subscript and a lower rank. A chain loses subscripts only when
case iii cuts it before s (s at subscript `index` > k); the states it loses, at p >= index, are then in the
chains case iii adds (current + s + the cut tail, loop-erased) at subscripts of at most k + p - index < p,
and when one of those loses a state in turn, the chains added then hold it lower still. So some live key
below (p, copy) always exists, and l^m is what the builder finds. Leaving the copies' keys out (four in five of
all keys at side 256: 83 of 105 M in sspfq's longest episode there) made the kernel 2-3x faster and its heaps
a fifth of their size, with the same chains (the tests against the builder, the golden records).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["chain_set", "episode_chains"]

_SHIFT = 32
_LOW = (1 << _SHIFT) - 1


@njit(cache=True)
def _grow(a, need):
    if need <= a.shape[0]:
        return a
    b = np.empty(max(need, 2 * a.shape[0]), a.dtype)
    b[: a.shape[0]] = a
    return b


@njit(cache=True)
def _sift_up(pool, base, i):
    while i > 0:
        parent = (i - 1) >> 1
        if pool[base + parent] <= pool[base + i]:
            break
        pool[base + parent], pool[base + i] = pool[base + i], pool[base + parent]
        i = parent


@njit(cache=True)
def _pop(pool, base, size):
    """Remove the smallest key of the heap pool[base:base + size]; returns size - 1."""
    size -= 1
    pool[base] = pool[base + size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        child = left
        if left + 1 < size and pool[base + left + 1] < pool[base + left]:
            child = left + 1
        if pool[base + i] <= pool[base + child]:
            break
        pool[base + i], pool[base + child] = pool[base + child], pool[base + i]
        i = child
    return size


@njit(cache=True)
def _relocate(pool, used, hbase, hcap, hsize, x):
    """Move state x's full heap to a segment twice its size at the end of the pool (grown if needed);
    returns (pool, used). Rare: a heap moves O(log size) times."""
    cap = max(4, 2 * hcap[x])
    pool = _grow(pool, used + cap)
    pool[used: used + hsize[x]] = pool[hbase[x]: hbase[x] + hsize[x]]
    hbase[x] = used
    hcap[x] = cap
    return pool, used + cap


@njit(cache=True)
def _push(pool, hbase, hsize, x, key):
    """Push `key` on state x's heap, which has room."""
    pool[hbase[x] + hsize[x]] = key
    _sift_up(pool, hbase[x], hsize[x])
    hsize[x] += 1


@njit(cache=True)
def _chain_set_kernel(path, n_states):
    """All chains of the state-chain `path` (goal first, no self-loops), in creation order: (flat, offsets)."""
    n = path.shape[0]
    buf = np.empty(max(16, 2 * n), np.int32)
    used = 0
    start = np.empty(16, np.int64)
    length = np.zeros(16, np.int64)
    n_chains = 1
    cur_id = 0
    cur = np.empty(max(1, n), np.int32)
    cur_len = 0
    pool = np.empty(max(64, 8 * n), np.int64)  # every state's heap is a segment of the pool
    pool_used = 0
    hbase = np.zeros(n_states, np.int64)
    hcap = np.zeros(n_states, np.int64)
    hsize = np.zeros(n_states, np.int64)
    where = np.full(n_states, -1, np.int64)  # loop-erasure scratch: position of a state on the walk
    walk = np.empty(max(1, n), np.int32)
    tmp = np.empty(max(1, n), np.int32)

    for t in range(n):
        s = path[t]
        index = 0
        m = -1
        while hsize[s] > 0:  # the smallest live (subscript, rank) of s: l^m
            key = pool[hbase[s]]
            pos = key >> _SHIFT
            cid = key & _LOW
            if pos <= (cur_len if cid == cur_id else length[cid]):
                index = pos
                m = cid
                break
            hsize[s] = _pop(pool, hbase[s], hsize[s])
        k = cur_len + 1
        if m >= 0 and k > index:  # i) a copy of l^m up to s becomes the current chain
            if m == cur_id:
                tmp[:index] = cur[:index]
            else:
                tmp[:index] = buf[start[m]: start[m] + index]
            buf = _grow(buf, used + cur_len)  # the old current chain goes to the buffer
            buf[used: used + cur_len] = cur[:cur_len]
            start[cur_id] = used
            length[cur_id] = cur_len
            used += cur_len
            start = _grow(start, n_chains + 1)
            length = _grow(length, n_chains + 1)
            cur_id = n_chains
            n_chains += 1
            cur[:index] = tmp[:index]  # its states keep their keys in l^m, which outrank its own (docstring)
            cur_len = index
            continue
        if m >= 0 and k < index:  # iii) l^m cut before s; current + s + its tail, loop-erased, added
            a = start[m]
            total = cur_len + 1 + length[m] - index
            tmp = _grow(tmp, total)
            tmp[:cur_len] = cur[:cur_len]
            tmp[cur_len] = s
            tmp[cur_len + 1: total] = buf[a + index: a + length[m]]
            length[m] = index - 1
            walk = _grow(walk, total)
            w = 0
            x = s
            for q in range(total + 1):  # one piece per repeat, and the walk left at the end
                last = q == total
                if not last:
                    x = tmp[q]
                    if where[x] < 0:
                        where[x] = w
                        walk[w] = x
                        w += 1
                        continue
                buf = _grow(buf, used + w)  # emit walk[:w] as a new chain
                buf[used: used + w] = walk[:w]
                start = _grow(start, n_chains + 1)
                length = _grow(length, n_chains + 1)
                start[n_chains] = used
                length[n_chains] = w
                for p in range(w):
                    y = walk[p]
                    if hsize[y] == hcap[y]:
                        pool, pool_used = _relocate(pool, pool_used, hbase, hcap, hsize, y)
                    _push(pool, hbase, hsize, y, ((p + 1) << _SHIFT) | n_chains)
                used += w
                n_chains += 1
                if last:
                    break
                qx = where[x]  # the walk goes on from the first x
                for p in range(qx + 1, w):
                    where[walk[p]] = -1
                w = qx + 1
            for p in range(w):
                where[walk[p]] = -1
        # (1), ii) and iii): s joins the current chain
        cur[cur_len] = s
        cur_len += 1
        if hsize[s] == hcap[s]:
            pool, pool_used = _relocate(pool, pool_used, hbase, hcap, hsize, s)
        _push(pool, hbase, hsize, s, (cur_len << _SHIFT) | cur_id)

    pool = np.empty(0, np.int64)  # the heaps' memory goes back before the output is built
    # all chains in creation order, the current one from its own array
    offsets = np.empty(n_chains + 1, np.int64)
    offsets[0] = 0
    for c in range(n_chains):
        offsets[c + 1] = offsets[c] + (cur_len if c == cur_id else length[c])
    flat = np.empty(offsets[n_chains], np.int32)
    for c in range(n_chains):
        if c == cur_id:
            flat[offsets[c]: offsets[c + 1]] = cur[:cur_len]
        else:
            flat[offsets[c]: offsets[c + 1]] = buf[start[c]: start[c] + length[c]]
    return flat, offsets


@njit(cache=True)
def episode_chains(traj, n):
    """The single-chain set of the episode traj[:n] (states >= 0, start first, goal last) as (flat, offsets), each
    chain goal first, in creation order, straight from the trajectory: what the training loop calls after each
    goal-reaching episode. It may hold chains of fewer than 2 states and repeats, which `chain_set` and the
    share-set (`qpp.learn.pieces.share_set.ChainStore.add_flat`) leave out."""
    path = np.empty(max(1, n), np.int64)
    m = 0
    top = 0
    for i in range(n - 1, -1, -1):  # goal first, consecutive repeats (collisions) once
        s = traj[i]
        if m == 0 or path[m - 1] != s:
            path[m] = s
            m += 1
            top = max(top, s)
    return _chain_set_kernel(path[:m], top + 1)


def chain_set(states) -> list[np.ndarray]:
    """The single-chain set of an episode's states (ints >= 0, start first, goal last) as int32 arrays,
    each chain goal first: `qpp.learn.chains.reference.single_chain_set`'s chains, in its order, without tuples
    (`episode_chains` without its chains of fewer than 2 states and its repeats)."""
    traj = np.asarray(states, dtype=np.int64).ravel()
    if traj.size and traj.min() < 0:
        raise ValueError("chain_set takes states >= 0")
    flat, offsets = episode_chains(traj, traj.shape[0])
    out, seen = [], set()
    for c in range(offsets.shape[0] - 1):
        chain = flat[offsets[c]: offsets[c + 1]]
        if chain.shape[0] >= 2:
            key = chain.tobytes()
            if key not in seen:
                seen.add(key)
                out.append(chain)
    return out
