"""Single-chain set of one episode (Chen & Wang, section 3.1; docs/readings.md §4, switch C).

The trajectory of an episode (start first, goal last) is reversed into the paper's
*state-chain* (goal first) and turned, by the paper's "Algorithm for generating
single-chain set" (section 3.1), into a set of loop-free *single-chains*. Every chain
is stored goal first, like the state-chain, so ``chain[i + 1] -> chain[i]`` is a move
the agent made; the SQ update of section 3.2 walks each chain from the goal outward.

The algorithm, as the paper writes it. The set starts with one empty current chain
``l`` and ``k = 1``, the 1-based position where the next element goes (always
``k == len(l) + 1``). For each element ``s`` of the state-chain:

(1) ``s`` is in no chain of the set (the current chain is a member of the set):
    append ``s`` to ``l``; ``k += 1``.
(2) otherwise ``l^m`` is the chain in which ``s`` has the smallest subscript and
    ``index`` is that (1-based) subscript; then

    i)   ``k > index``: the old current chain is kept as it is (without ``s``); a new
         current chain is made, a copy of ``l^m`` from the goal up to and including
         ``s``; ``k = len(new chain) + 1``.
    ii)  ``k == index``: append ``s`` to ``l``; ``k += 1``.
    iii) ``k < index``: ``l^m`` is truncated to its elements before ``s``; a new
         chain ``l + [s] + (elements of l^m after s)`` is added to the set; ``s`` is
         appended to the current chain; ``k += 1``.

Our readings (the paper leaves these open):

* Ties for ``l^m``: when ``s`` has the same smallest subscript in several chains, the
  earliest-created chain is ``l^m``. Chains keep their creation rank when truncated.
* Self-loops: a state equal to the one before it (a collision with a wall or obstacle
  leaves the agent in place) is not a move; consecutive duplicates are dropped before
  the algorithm runs (``drop_self_loops``). ``ChainSetBuilder.add`` itself processes
  whatever it is given.
* Output: all chains, old ones and the current one, in creation order; chains of
  length < 2 are dropped (they hold no transition, e.g. a one-state episode gives
  ``[]``), and exact duplicates are dropped, keeping the first. Chains that are a
  prefix of another are kept (the paper keeps them).
* States are compared by ``==``/hash only; they are never ordered, so any hashable
  values work and the output does not depend on their type.
* **Fix to case iii (documented deviation).** As written, case iii can build a chain
  with a repeated state: the part of ``l^m`` after ``s`` may hold a state ``z`` that is
  already on the current chain ``l``. Minimal counterexample (found by exhaustive
  search; forward trajectory) ``6 5 1 5 6 3 5 4 3 2 1 G``: at its last element the
  current chain is ``G 1 5``, ``l^m = G 1 2 3 6 5`` and ``s = 6``, so the new chain
  would be ``G 1 5 6 5``. Merely cutting that chain at the repeat loses states: for
  ``6 5 1 7 5 6 3 5 4 3 2 1 G`` the new chain ``G 1 5 6 5 7`` cut to ``G 1 5 6``
  drops ``7`` from the set although ``7 -> 5`` was a move. So we *loop-erase* the new
  chain instead: walking it from the goal, when a state ``z`` repeats, the part before
  the repeat is one chain and the walk goes on from the first ``z`` (``z`` reached by
  the shorter route, along ``l``). Here that gives ``G 1 5 6`` and ``G 1 5 7``. When
  the new chain has no repeat (always, in the paper's examples) this is exactly the
  paper's rule. With it every chain starts at the goal, has no repeated state, every
  consecutive pair is a move of the episode, every state of the episode lies on some
  chain, and the last current chain runs from the goal to the start.

Cost: a dict maps each state to a heap of ``(subscript, chain rank)`` entries with lazy
deletion, so finding ``l^m`` is amortised O(log n) and an append is O(log n); the rest
is the copying that cases i and iii themselves do. Lazy deletion is exact because a
chain that is not current is only ever truncated and the current chain only grows: an
entry ``(p, c)`` is live iff ``p <= len(chain c)``. (Case iii gives every state it removes
from ``l^m`` a new entry with a smaller subscript, so a stale entry is never the minimum;
the check is a safeguard.) A 10,000-step random walk on a 20x20 grid takes ~0.03 s.
"""

from __future__ import annotations

import heapq
from collections.abc import Hashable, Iterable, Sequence

__all__ = ["ChainSetBuilder", "drop_self_loops", "loop_erase", "single_chain_set"]


def drop_self_loops(states: Iterable[Hashable]) -> list:
    """Copy of ``states`` without consecutive duplicates (self-loops from collisions)."""
    out: list = []
    for s in states:
        if not out or out[-1] != s:
            out.append(s)
    return out


def loop_erase(path: Sequence[Hashable]) -> list[list]:
    """Split ``path`` (goal first) into loop-free chains, the fix to case iii.

    Walking ``path``, when a state repeats, the walk so far is emitted as one chain and
    the walk goes on from the state's first occurrence. A loop-free path gives
    ``[list(path)]``.
    """
    pieces: list[list] = []
    walk: list = []
    where: dict = {}
    for x in path:
        q = where.get(x)
        if q is None:
            where[x] = len(walk)
            walk.append(x)
        else:
            pieces.append(walk[:])
            for y in walk[q + 1:]:
                del where[y]
            del walk[q + 1:]
    pieces.append(walk)
    return pieces


class ChainSetBuilder:
    """Step-wise form of the paper's algorithm 3.1 (see the module docstring).

    ``chains``: optional initial chains (list of lists, each goal first, no repeated
    state), in creation order. ``current``: the current chain, as an index into
    ``chains`` or as a list (matched by identity, then by equality, among ``chains``;
    if absent it is appended as the newest chain). Defaults: no chains gives the
    paper's start, one empty current chain; chains without ``current`` make the last
    chain current.
    """

    __slots__ = ("_chains", "_cur", "_heaps")

    def __init__(self, chains: Sequence[Sequence[Hashable]] | None = None,
                 current: int | Sequence[Hashable] | None = None) -> None:
        self._chains: list[list] = [list(c) for c in chains] if chains is not None else []
        if current is None:
            if not self._chains:
                self._chains.append([])
            self._cur = len(self._chains) - 1
        elif hasattr(current, "__index__"):
            current = current.__index__()
            if not -len(self._chains) <= current < len(self._chains):
                raise IndexError(f"current={current} is not an index into {len(self._chains)} chains")
            self._cur = current % len(self._chains)
        else:
            idx = None
            if chains is not None:
                idx = next((i for i, c in enumerate(chains) if c is current), None)
            if idx is None:
                cur_list = list(current)
                idx = next((i for i, c in enumerate(self._chains) if c == cur_list), None)
                if idx is None:
                    self._chains.append(cur_list)
                    idx = len(self._chains) - 1
            self._cur = idx
        self._heaps: dict = {}
        for cid, chain in enumerate(self._chains):
            if len(set(chain)) != len(chain):
                raise ValueError(f"chain {cid} has a repeated state: {chain!r}")
            self._register(cid, 0)

    # -- internals ---------------------------------------------------------------
    def _register(self, cid: int, start: int) -> None:
        """Index the elements ``start:`` of chain ``cid``."""
        heaps = self._heaps
        chain = self._chains[cid]
        for pos in range(start, len(chain)):
            h = heaps.get(chain[pos])
            if h is None:
                heaps[chain[pos]] = [(pos + 1, cid)]
            else:
                heapq.heappush(h, (pos + 1, cid))

    def _lookup(self, s: Hashable) -> tuple[int, int] | None:
        """``(index, rank of l^m)`` for ``s``, or None if ``s`` is in no chain."""
        h = self._heaps.get(s)
        if not h:
            return None
        chains = self._chains
        while h:
            pos, cid = h[0]
            if pos <= len(chains[cid]):
                return pos, cid
            heapq.heappop(h)
        return None

    def _append_current(self, s: Hashable) -> None:
        cur = self._chains[self._cur]
        cur.append(s)
        self._register(self._cur, len(cur) - 1)

    # -- public ------------------------------------------------------------------
    @property
    def current(self) -> list:
        """Copy of the current chain (goal first)."""
        return list(self._chains[self._cur])

    @property
    def k(self) -> int:
        """1-based position where the next element goes: ``len(current) + 1``."""
        return len(self._chains[self._cur]) + 1

    def add(self, s: Hashable) -> None:
        """Process one element ``s`` of the reversed trajectory (paper 3.1, step 2)."""
        hit = self._lookup(s)
        if hit is None:  # (1) s is new
            self._append_current(s)
            return
        index, m = hit
        k = len(self._chains[self._cur]) + 1
        if k > index:  # i) old current kept; new current = l^m up to s
            self._chains.append(self._chains[m][:index])
            self._cur = len(self._chains) - 1
            self._register(self._cur, 0)
        elif k == index:  # ii)
            self._append_current(s)
        else:  # iii) l^m truncated before s; new chain l + s + tail (loop-erased)
            lm = self._chains[m]
            tail = lm[index:]
            del lm[index - 1:]
            for piece in loop_erase(self._chains[self._cur] + [s] + tail):
                self._chains.append(piece)
                self._register(len(self._chains) - 1, 0)
            self._append_current(s)

    def extend(self, states: Iterable[Hashable]) -> None:
        """``add`` each element of ``states`` in turn."""
        for s in states:
            self.add(s)

    def chains(self) -> list[tuple]:
        """All chains, the current one included, in creation order (nothing dropped)."""
        return [tuple(c) for c in self._chains]


def single_chain_set(states: Iterable[Hashable]) -> list[tuple]:
    """states: the states of one episode in visiting order (start first, goal last; any hashable values).
    Returns the single-chain set as a list of tuples, each chain goal first (reversed order).

    Self-loops are dropped, the trajectory is reversed into the state-chain and fed to
    ``ChainSetBuilder``; chains of length < 2 and exact duplicates (keeping the first)
    are dropped from the result, which is in creation order.
    """
    path = drop_self_loops(states)
    builder = ChainSetBuilder()
    builder.extend(reversed(path))
    out: dict[tuple, None] = {}
    for c in builder.chains():
        if len(c) >= 2:
            out.setdefault(c, None)
    return list(out)
