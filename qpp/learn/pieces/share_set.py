"""Switches C and S: chains as flat arrays, the SQ update (paper 3.2, Algorithm 3.1) and the share-set (3.3).

A chain is a tuple of states, goal first (``qpp.learn.chains.reference.single_chain_set``). For the kernels, chains are
stored flat: ``states[offsets[c]:offsets[c+1]]`` is chain c, and ``actions[j]`` is the action that led from
``states[j]`` (earlier) to ``states[j-1]`` (later); -1 at each chain's goal.

SQ update (SPEC 4 C): for every chain, from the goal outward, each consecutive pair (later l(i-1), earlier
l(i)) gets Q(earlier, a*) <- (1-lambda) Q(earlier, a*) + lambda (r + gamma max_a Q(later, a)), a* the action
from earlier to later, r the last reward observed for (earlier, a*). Algorithm 3.1, line 10, swaps the names
of `state` and `prestate`; we follow the Bellman direction that its text describes.

Share-set (Algorithm 3.2): the union of all episodes' chain sets, identical chains stored once. With switch
S the SQ update runs over the whole share-set at the end of every episode that reached the goal; without
it, over that episode's chain set only. The share-set is kept whenever C, S, T or E needs it (E counts its
start-goal chains, T counts how many chains hold each state).
"""

from __future__ import annotations

import hashlib

import numpy as np
from numba import njit

from qpp.learn.core import q_update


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
def sq_update(Q, states, actions, offsets, c0, c1, obs_reward, gamma, goal, lr):
    """The SQ update over chains c0..c1-1, each from the goal outward; returns the number of updates."""
    updates = 0
    for c in range(c0, c1):
        for j in range(offsets[c] + 1, offsets[c + 1]):
            earlier = states[j]
            a = actions[j]
            q_update(Q, earlier, a, states[j - 1], obs_reward[earlier, a], gamma, goal, lr)
            updates += 1
    return updates


class ChainStore:
    """Chains as flat, growing arrays; with ``unique=True`` it is the share-set (identical chains once)."""

    def __init__(self, next_state: np.ndarray, start: int, unique: bool = True) -> None:
        self._next_state = next_state
        self._start = start
        self._unique = unique
        self._seen: set[bytes] = set()
        """128-bit digests of the stored chains: identity checks without keeping every chain as a tuple."""
        self._states = np.empty(1024, dtype=np.int64)
        self._actions = np.empty(1024, dtype=np.int64)
        self._offsets = [0]
        self.holding = np.zeros(next_state.shape[0], dtype=np.int64)
        """Number of chains that contain each state (each chain holds a state at most once)."""
        self.n_joining = 0
        """Chains whose far end is the start: distinct start-goal routes."""

    def __len__(self) -> int:
        return len(self._offsets) - 1

    @property
    def total_length(self) -> int:
        """Total number of states over all chains."""
        return self._offsets[-1]

    def add(self, chains) -> int:
        """Add chains (tuples of ints, goal first); returns how many were new."""
        added = 0
        for chain in chains:
            arr = np.asarray(chain, dtype=np.int64)
            if self._unique:
                key = hashlib.blake2b(arr.tobytes(), digest_size=16).digest()
                if key in self._seen:
                    continue
                self._seen.add(key)
            end = self._offsets[-1]
            need = end + len(arr)
            if need > len(self._states):
                cap = max(need, 2 * len(self._states))
                self._states = np.resize(self._states, cap)
                self._actions = np.resize(self._actions, cap)
            self._states[end:need] = arr
            chain_actions(self._next_state, arr, self._actions[end:need])
            self._offsets.append(need)
            self.holding[arr] += 1
            if arr[-1] == self._start:
                self.n_joining += 1
            added += 1
        return added

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(states, actions, offsets) views for the kernels."""
        end = self._offsets[-1]
        return self._states[:end], self._actions[:end], np.asarray(self._offsets, dtype=np.int64)
