"""Switch C's hot path: the single-chain set of one episode (paper 3.1) as a numba kernel on int states.

The training loop calls `episode_chains` on an episode's trajectory; `chain_set` computes exactly what :func:`qpp.learn.chains.reference.single_chain_set` computes (the readings and the fix
to case iii documented there; tests compare the two on random and adversarial trajectories), for states
that are non-negative ints, as int32 arrays instead of tuples. The pure-Python builder stays the
reference; it spent ~3 us a state in per-element heap and list work (half of an sspfq run on env1). Measured
on 5000-step random walks on a 20 x 20 grid: this kernel 0.4 us a state, `chain_set` with its Python
wrapper 0.8 us; sspfq on env1 went from 0.29 s to 0.16 s a run, with bit-identical results.

Layout inside the kernel: the chains form a forest. A chain made by case i starts with a copy of l^m's
prefix; it records m (`parent[c]`) and the prefix's length (`pre[c]`) and stores only the states after it, in
one growing buffer (`buf`, from `start[c]`; `length[c]` is the whole chain's length). The current chain, the
only one that grows, has an array of its own (the copied prefix written out) and its own states go to the
buffer when case i replaces it. (The current chain is never the one case iii truncates: a state on it has a
subscript below k.) A chain's states never change once stored; case iii only lowers its length, so a copy
still reads its prefix from its parent.

l^m needs no heap: each state keeps one key, ``subscript << 32 | chain rank``, the smallest of the entries
the kernel records for it (`low`), and that key is always live (its subscript within its chain's length),
so it is the smallest live (subscript, rank) the builder looks for. Why:
- A chain loses subscripts only when case iii cuts l^m before s (s at subscript `index` > k). Every state it
  loses, at a subscript p >= index, is on the walk case iii loop-erases (current + s + the cut tail, where
  it sits at k + p - index < p) and so on one of the chains case iii adds, at a subscript no larger. So
  when a state's smallest key dies, a smaller one is recorded in the same step; a key that is not the
  smallest can die without changing it.
- Case i's copy of l^m's prefix records no entries: at each of its subscripts p the copied chain (or the
  chain it copied from, and so on) holds the same state at the same p with a lower rank while it keeps p,
  and once it loses p the chains case iii added hold the state below p (above). Its entries are never the
  smallest live ones.
The kernel checks the first point as it goes (a dead smallest key raises). Measured on sspfq's longest
episode at side 256 (480,977 steps, 105 M chain states, 83 M of them copied prefixes): the heaps this
replaces (a heap of keys a state, in one pool) took 15.4 s and 3.2 GB there; this kernel 1.4 s and no
memory beyond the chains and a few arrays a state, with the same chains (tests against the builder, the
golden records, that episode and the four next longest replayed bit for bit).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["chain_set", "episode_chains", "fill_chain"]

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
def _record(low, x, key):
    """Keep `key` as state x's smallest if it is."""
    if low[x] < 0 or key < low[x]:
        low[x] = key


@njit(cache=True)
def _new_chain(start, length, parent, pre, c):
    """Room for chain c in the per-chain arrays; c starts as a chain of its own (no parent, no copied prefix)."""
    start = _grow(start, c + 1)
    length = _grow(length, c + 1)
    parent = _grow(parent, c + 1)
    pre = _grow(pre, c + 1)
    parent[c] = -1
    pre[c] = 0
    return start, length, parent, pre


@njit(cache=True)
def fill_chain(states, start, parent, pre, c, lo, hi, out, at):
    """out[at:at + hi - lo] = chain c's states at subscripts lo + 1..hi of a chain forest (`episode_chains`): its
    own states, and those it copied from its parent, and so on up."""
    while hi > lo:
        own = pre[c]
        if hi > own:
            a = max(lo, own)
            out[at + a - lo: at + hi - lo] = states[start[c] + a - own: start[c] + hi - own]
            hi = a
        c = parent[c]


@njit(cache=True)
def _chain_set_kernel(path, n_states):
    """All chains of the state-chain `path` (goal first, no self-loops), in creation order, as a chain forest
    (states, start, length, parent, pre): see `episode_chains`."""
    n = path.shape[0]
    buf = np.empty(max(16, n), np.int32)  # every chain's own states (those after its copied prefix)
    used = 0
    start = np.empty(16, np.int64)
    length = np.zeros(16, np.int64)
    parent = np.empty(16, np.int64)
    pre = np.empty(16, np.int64)
    start, length, parent, pre = _new_chain(start, length, parent, pre, 0)
    n_chains = 1
    cur_id = 0
    cur = np.empty(max(1, n), np.int32)
    cur_len = 0
    low = np.full(n_states, -1, np.int64)  # each state's smallest key (docstring); -1: none yet
    where = np.full(n_states, -1, np.int64)  # loop-erasure scratch: position of a state on the walk
    walk = np.empty(max(1, n), np.int32)
    tmp = np.empty(max(1, n), np.int32)

    for t in range(n):
        s = path[t]
        index = 0
        m = -1
        key = low[s]
        if key >= 0:  # the smallest live (subscript, rank) of s: l^m
            index = key >> _SHIFT
            m = key & _LOW
            if index > (cur_len if m == cur_id else length[m]):
                raise AssertionError("episode_chains: a state's smallest key is not live (module docstring)")
        k = cur_len + 1
        if m >= 0 and k > index:  # i) a copy of l^m up to s becomes the current chain
            if m == cur_id:
                tmp[:index] = cur[:index]
            else:
                fill_chain(buf, start, parent, pre, m, 0, index, tmp, 0)
            own = cur_len - pre[cur_id]  # the old current chain's own states go to the buffer
            buf = _grow(buf, used + own)
            buf[used: used + own] = cur[pre[cur_id]: cur_len]
            start[cur_id] = used
            length[cur_id] = cur_len
            used += own
            start, length, parent, pre = _new_chain(start, length, parent, pre, n_chains)
            parent[n_chains] = m  # the new chain's first `index` states are m's
            pre[n_chains] = index
            cur_id = n_chains
            n_chains += 1
            cur[:index] = tmp[:index]  # no entries for the copy (docstring)
            cur_len = index
            continue
        if m >= 0 and k < index:  # iii) l^m cut before s; current + s + its tail, loop-erased, added
            total = cur_len + 1 + length[m] - index
            tmp = _grow(tmp, total)
            tmp[:cur_len] = cur[:cur_len]
            tmp[cur_len] = s
            fill_chain(buf, start, parent, pre, m, index, length[m], tmp, cur_len + 1)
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
                start, length, parent, pre = _new_chain(start, length, parent, pre, n_chains)
                start[n_chains] = used
                length[n_chains] = w
                for p in range(w):
                    _record(low, walk[p], ((p + 1) << _SHIFT) | n_chains)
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
        _record(low, s, (cur_len << _SHIFT) | cur_id)

    own = cur_len - pre[cur_id]  # the current chain's own states too
    buf = _grow(buf, used + own)
    buf[used: used + own] = cur[pre[cur_id]: cur_len]
    start[cur_id] = used
    length[cur_id] = cur_len
    used += own
    return buf[:used], start[:n_chains], length[:n_chains], parent[:n_chains], pre[:n_chains]


@njit(cache=True)
def episode_chains(traj, n):
    """The single-chain set of the episode traj[:n] (states >= 0, start first, goal last), each chain goal first,
    in creation order, straight from the trajectory: what the training loop calls after each goal-reaching
    episode. It may hold chains of fewer than 2 states and repeats, which `chain_set` and the share-set
    (`qpp.learn.pieces.share_set.ChainStore.add_forest`) leave out.

    Returned as a chain forest ``(states, start, length, parent, pre)``: chain c has length[c] states, of which
    the first pre[c] are those of chain parent[c] (case i's copy of l^m's prefix; pre 0 and parent -1 for a
    chain of its own) and the rest are ``states[start[c]:]``; `fill_chain` writes them out. Most chain states
    of a long episode are copied prefixes (four in five at side 256), which the forest holds once."""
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


@njit(cache=True)
def _forest_chains(states, start, length, parent, pre):
    """The forest's chains written out one after another: (flat, offsets)."""
    n_chains = start.shape[0]
    offsets = np.empty(n_chains + 1, np.int64)
    offsets[0] = 0
    for c in range(n_chains):
        offsets[c + 1] = offsets[c] + length[c]
    flat = np.empty(offsets[n_chains], np.int32)
    for c in range(n_chains):
        fill_chain(states, start, parent, pre, c, 0, length[c], flat, offsets[c])
    return flat, offsets


def chain_set(states) -> list[np.ndarray]:
    """The single-chain set of an episode's states (ints >= 0, start first, goal last) as int32 arrays,
    each chain goal first: `qpp.learn.chains.reference.single_chain_set`'s chains, in its order, without tuples
    (`episode_chains` without its chains of fewer than 2 states and its repeats)."""
    traj = np.asarray(states, dtype=np.int64).ravel()
    if traj.size and traj.min() < 0:
        raise ValueError("chain_set takes states >= 0")
    flat, offsets = _forest_chains(*episode_chains(traj, traj.shape[0]))
    out, seen = [], set()
    for c in range(offsets.shape[0] - 1):
        chain = flat[offsets[c]: offsets[c + 1]]
        if chain.shape[0] >= 2:
            key = chain.tobytes()
            if key not in seen:
                seen.add(key)
                out.append(chain)
    return out
