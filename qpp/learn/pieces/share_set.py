"""Switches C and S: chains as flat arrays, the SQ update (paper 3.2, Algorithm 3.1) and the share-set (3.3).

A chain is a tuple of states, goal first (``qpp.learn.chains.reference.single_chain_set``). For the kernels, chains are
stored flat: ``states[offsets[c]:offsets[c+1]]`` is chain c, and ``actions[j]`` is the action that led from
``states[j]`` (earlier) to ``states[j-1]`` (later); -1 at each chain's goal.

SQ update (docs/readings.md §4 C): for every chain, from the goal outward, each consecutive pair (later l(i-1), earlier
l(i)) gets Q(earlier, a*) <- (1-lambda) Q(earlier, a*) + lambda (r + gamma max_a Q(later, a)), a* the action
from earlier to later, r the last reward observed for (earlier, a*). Algorithm 3.1, line 10, swaps the names
of `state` and `prestate`; we follow the Bellman direction that its text describes.

Share-set (Algorithm 3.2): the union of all episodes' chain sets, identical chains stored once. With switch
S the SQ update runs over the whole share-set at the end of every episode that reached the goal; without
it, over that episode's chain set only. The share-set is kept whenever C, S, T or E needs it (E counts its
start-goal chains, T counts how many chains hold each state). `ShareSet`, `ChainUpdate` (C) and `ShareUpdate`
(S) are the between-episode pieces (``qpp.learn.between``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from qpp.learn.chains.kernel import _grow, episode_chains, fill_chain
from qpp.learn.core import MAX, max_q, q_update
from qpp.tracking import schema as S


@njit(cache=True)
def chain_actions(next_state, chain, out):
    """out[i] = the action that moves chain[i] to chain[i-1] (out[0] = -1)."""
    out[0] = -1
    n_actions = next_state.shape[1]
    for i in range(1, chain.shape[0]):
        earlier = chain[i]
        later = chain[i - 1]
        out[i] = -1
        for a in range(n_actions):
            if next_state[earlier, a] == later:
                out[i] = a
                break


@njit(cache=True)
def sq_update(Q, u, states, actions, offsets, c0, c1, obs_reward):
    """The SQ update (with the update `u`) over chains c0..c1-1, each from the goal outward; returns the number
    of updates. Under Q-learning's target (`MAX`) it runs `_sq_max`, which computes the same values in the same
    order with each row's maximum kept up to date; otherwise (expected SARSA) `q_update` pair by pair."""
    if u.kind == MAX:
        return _sq_max(Q, u, states, actions, offsets, c0, c1, obs_reward)
    return sq_pairs(Q, u, states, actions, offsets, c0, c1, obs_reward)


@njit(cache=True)
def sq_pairs(Q, u, states, actions, offsets, c0, c1, obs_reward):
    """`sq_update` as Algorithm 3.1 states it: `q_update` on every pair (under `MAX` its target scans the later
    state's row; `_sq_max` computes the same without that pass)."""
    updates = 0
    for c in range(c0, c1):
        for j in range(offsets[c] + 1, offsets[c + 1]):
            earlier = states[j]
            a = actions[j]
            q_update(Q, u, earlier, a, states[j - 1], obs_reward[earlier, a])
            updates += 1
    return updates


@njit(cache=True)
def _sq_max(Q, u, states, actions, offsets, c0, c1, obs_reward):
    """`sq_update` under the `MAX` target, bit for bit: the same updates in the same order, each
    Q(e, a) <- Q(e, a) + lr (r + gamma(l) max_b Q(l, b) - Q(e, a)) (`q_update`), but max_b Q(l, b) is read from
    `best`, every row's maximum (`max_q`), instead of a pass over the row. A sweep spends most of its time on that
    pass: the later state of a pair is the earlier state of the pair before, whose row was just written, so each
    update waited on the previous one's row. `best` is computed once a sweep and kept exact: after a write,
    a new value above the row's maximum is the maximum; one below it that replaced a value below it leaves the
    maximum; anything else (a tie, the maximum lowered, NaN) recomputes the row with `max_q`."""
    best = np.empty(Q.shape[0])
    for s in range(Q.shape[0]):
        best[s] = max_q(Q, s)
    goal, gamma, lr = u.goal, u.gamma, u.lr
    updates = 0
    for c in range(c0, c1):
        for j in range(offsets[c] + 1, offsets[c + 1]):
            e = states[j]
            a = actions[j]
            later = states[j - 1]
            r = obs_reward[e, a]
            target = r if later == goal else r + gamma[later] * best[later]
            old = Q[e, a]
            new = old + lr * (target - old)
            Q[e, a] = new
            top = best[e]
            if new > top:
                best[e] = new
            elif not (new < top and old < top):
                best[e] = max_q(Q, e)
            updates += 1
    return updates


_EMPTY = -1
"""A free slot of the share-set's hash table."""

STATE = np.int32
"""The share-set's states: a map has fewer than 2**31 cells, and at benchmark size (256 x 256) the share-set's
states and actions are most of a chain preset's memory (int32 and int8: 5 bytes a state instead of 16)."""
ACTION = np.int8
"""The share-set's actions (at most 8, and -1 at a chain's goal)."""


@njit(cache=True)
def _chain_hash(states, a, b):
    """An int64 FNV-1a style hash of the chain states[a:b] (wraps around; exactness comes from comparing)."""
    h = -3750763034362895579  # FNV offset basis as a signed int64
    for j in range(a, b):
        h = (h ^ states[j]) * 1099511628211
    return h


@njit(cache=True)
def _find(slots, hashes, st, off, flat, a, b, h):
    """(index of the stored chain equal to flat[a:b] or -1, the slot where the probe ended)."""
    mask = slots.shape[0] - 1
    i = h & mask
    n = b - a
    while slots[i] != _EMPTY:
        k = slots[i]
        if hashes[k] == h and off[k + 1] - off[k] == n:
            base = off[k]
            same = True
            for j in range(n):
                if st[base + j] != flat[a + j]:
                    same = False
                    break
            if same:
                return k, i
        i = (i + 1) & mask
    return -1, i


@njit(cache=True)
def _rehash(slots, hashes, n):
    """A table twice the size of `slots` holding chains 0..n-1."""
    out = np.full(2 * slots.shape[0], _EMPTY, slots.dtype)
    mask = out.shape[0] - 1
    for k in range(n):
        i = hashes[k] & mask
        while out[i] != _EMPTY:
            i = (i + 1) & mask
        out[i] = k
    return out


@njit(cache=True)
def _add_forest(states, start, length, parent, pre, c, min_len, unique, next_state, goal_start, st, ac, off, hashes,
                slots, holding, n):
    """Append the chains c, c+1, ... of a chain forest (`episode_chains`) of at least `min_len` states to the store
    (st, ac: filled, never grown here; off, hashes, slots: grown when full) of n chains, with `unique` skipping
    those it holds already. Stops before the first chain that does not fit in st, for the caller to grow it.

    Returns (next chain, off, hashes, slots, chains now, chains added, added chains whose far end is the start)."""
    added = 0
    joining = 0
    n_forest = start.shape[0]
    while c < n_forest:
        size = length[c]
        if size < min_len:
            c += 1
            continue
        end = off[n]
        if end + size > st.shape[0]:
            break
        chain = st[end: end + size]  # written out where it would be stored; kept only if new
        fill_chain(states, start, parent, pre, c, 0, size, chain, 0)
        c += 1
        h = _chain_hash(chain, 0, size)
        slot = -1
        if unique:
            k, slot = _find(slots, hashes, st, off, chain, 0, size, h)
            if k >= 0:
                continue
        chain_actions(next_state, chain, ac[end: end + size])
        off = _grow(off, n + 2)
        hashes = _grow(hashes, n + 1)
        off[n + 1] = end + size
        hashes[n] = h
        for j in range(size):
            holding[chain[j]] += 1
        if chain[size - 1] == goal_start:
            joining += 1
        n += 1
        added += 1
        if unique:
            slots[slot] = n - 1
            if 2 * n > slots.shape[0]:
                slots = _rehash(slots, hashes, n)
    return c, off, hashes, slots, n, added, joining


GROWTH = 1.25
"""The share-set's states and actions grow by this factor, in place (`numpy.ndarray.resize`: the old states are
not copied, and a grown array is touched only as far as it is written), so that at benchmark size its growth
does not hold two copies of it at once."""


class ChainStore:
    """Chains as flat, growing arrays; with ``unique=True`` it is the share-set (identical chains once).

    The arrays and the identity check (a hash table of the stored chains, compared state by state) live in
    numba kernels: one `add_forest` call a goal-reaching episode.
    """

    def __init__(self, next_state: np.ndarray, start: int, unique: bool = True) -> None:
        self._next_state = next_state
        self._start = start
        self._unique = unique
        self._states = np.empty(1024, dtype=STATE)
        self._actions = np.empty(1024, dtype=ACTION)
        self._offsets = np.zeros(64, dtype=np.int64)
        self._hashes = np.empty(64, dtype=np.int64)
        self._slots = np.full(128, _EMPTY, dtype=np.int32)
        self._n = 0
        self.holding = np.zeros(next_state.shape[0], dtype=np.int64)
        """Number of chains that contain each state (each chain holds a state at most once)."""
        self.n_joining = 0
        """Chains whose far end is the start: distinct start-goal routes."""

    def __len__(self) -> int:
        return self._n

    @property
    def total_length(self) -> int:
        """Total number of states over all chains."""
        return int(self._offsets[self._n])

    def add_forest(self, states, start, length, parent, pre, min_len: int = 2) -> int:
        """Add the chains of a chain forest (`episode_chains`) of at least `min_len` states, in its order; returns
        how many were new. It grows the store in place, which numpy refuses while a view from `arrays` is alive."""
        added = 0
        c = 0
        while True:
            (c, self._offsets, self._hashes, self._slots, self._n, new, joining) = _add_forest(
                states, start, length, parent, pre, c, min_len, self._unique, self._next_state, self._start,
                self._states, self._actions, self._offsets, self._hashes, self._slots, self.holding, self._n)
            added += new
            self.n_joining += joining
            if c == start.shape[0]:
                return added
            need = int(self._offsets[self._n]) + int(length[c])
            size = max(need, int(GROWTH * self._states.shape[0]))
            self._states.resize(size)  # refused (ValueError) while a view from `arrays` is alive
            self._actions.resize(size)

    def add(self, chains) -> int:
        """Add chains (sequences of ints, goal first); returns how many were new."""
        arrays = [np.asarray(chain, dtype=STATE).ravel() for chain in chains]
        if not arrays:
            return 0
        length = np.array([len(a) for a in arrays], dtype=np.int64)
        start = np.zeros(len(arrays), dtype=np.int64)
        start[1:] = np.cumsum(length)[:-1]
        none = np.full(len(arrays), -1, dtype=np.int64)
        return self.add_forest(np.concatenate(arrays), start, length, none, np.zeros_like(none), min_len=1)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(states, actions, offsets) views for the kernels."""
        end = self._offsets[self._n]
        return self._states[:end], self._actions[:end], self._offsets[: self._n + 1]


class ShareSet:
    """The share-set as the between-episode pieces read it (Algorithm 3.2), kept whenever C, S, T or E needs it:
    after each episode that reached the goal its chains (`episode_chains`) join the store. `chains` holds them
    (None after a miss); `contributing` counts the goal-reaching episodes that added a start-goal chain
    (``epsilon.count: episodes``). Records the store's size and total length after every episode."""

    def __init__(self, tables) -> None:
        self.store = ChainStore(tables.next_state, tables.start)
        self.chains: tuple[np.ndarray, ...] | None = None
        self.contributing = 0

    def after_episode(self, run) -> int:
        """Add the episode's chains (no Q value changes: 0)."""
        self.chains = None
        if run.reached:
            self.chains = episode_chains(run.mem.traj_s, run.steps + 1)
            joining = self.store.n_joining
            self.store.add_forest(*self.chains)
            self.contributing += self.store.n_joining > joining
        run.record(S.SHARE_SET_SIZE, len(self.store))
        run.record(S.SHARE_SET_LENGTH, self.store.total_length)
        return 0


def _sq(run, store: ChainStore) -> int:
    """The SQ update over every chain of `store` with the run's update at the ended episode's rate."""
    states, actions, offsets = store.arrays()
    return sq_update(run.Q, run.episode_update(), states, actions, offsets, 0, len(store), run.mem.obs_reward)


class ChainUpdate:
    """Switch C without S: after each goal-reaching episode, the SQ update over that episode's own chain set."""

    uses_share_set = True

    @classmethod
    def alloc(cls, tables, algo, max_steps: int) -> ChainUpdate | None:
        """The hook of the variant `algo` (its ``chains`` node), or None when C is off or S is on."""
        return cls(tables) if algo.chains.enabled and not algo.chains.share else None

    def __init__(self, tables) -> None:
        self.tables = tables

    def after_episode(self, run) -> int:
        """The Q values updated."""
        if run.share.chains is None:
            return 0
        store = ChainStore(self.tables.next_state, self.tables.start)
        store.add_forest(*run.share.chains)
        return _sq(run, store)


class ShareUpdate:
    """Switch S (with C): after each goal-reaching episode, the SQ update over the whole share-set."""

    uses_share_set = True

    @classmethod
    def alloc(cls, tables, algo, max_steps: int) -> ShareUpdate | None:
        """The hook of the variant `algo` (its ``chains`` node), or None when C or S is off."""
        return cls() if algo.chains.enabled and algo.chains.share else None

    def after_episode(self, run) -> int:
        """The Q values updated."""
        return 0 if run.share.chains is None else _sq(run, run.share.store)
