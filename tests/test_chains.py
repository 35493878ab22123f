"""Tests for qpp.learn.chains, the single-chain set of paper section 3.1 (docs/readings.md §4, switch C)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qpp.learn.chains.reference import ChainSetBuilder, drop_self_loops, loop_erase, single_chain_set

G = "G"


# --------------------------------------------------------------------------------------
# A slow, literal transcription of the paper's algorithm, for differential testing.
# ``fix=False`` is the paper exactly as written (case iii may build a chain with a loop).
# --------------------------------------------------------------------------------------
def _reference(states, fix=True):
    rev = list(reversed(drop_self_loops(states)))
    chains, cur = [[]], 0
    for s in rev:
        l = chains[cur]
        k = len(l) + 1
        best = None  # (index, chain rank); strict < keeps the earliest chain on ties
        for cid, c in enumerate(chains):
            if s in c:
                p = c.index(s) + 1
                if best is None or p < best[0]:
                    best = (p, cid)
        if best is None:
            l.append(s)
            continue
        index, m = best
        if k > index:
            chains.append(list(chains[m][:index]))
            cur = len(chains) - 1
        elif k == index:
            l.append(s)
        else:
            lm = chains[m]
            tail = lm[index:]
            del lm[index - 1:]
            new = l + [s] + tail
            if fix:  # loop erasure, written independently of qpp.learn.chains.reference.loop_erase
                while True:
                    seen, rep = {}, None
                    for i, x in enumerate(new):
                        if x in seen:
                            rep = (seen[x], i)
                            break
                        seen[x] = i
                    if rep is None:
                        chains.append(new)
                        break
                    q, r = rep
                    chains.append(new[:r])
                    new = new[:q + 1] + new[r + 1:]
            else:
                chains.append(new)
            l.append(s)
    return list(dict.fromkeys(tuple(c) for c in chains if len(c) >= 2))


# --------------------------------------------------------------------------------------
# The paper's own configurations
# --------------------------------------------------------------------------------------
def test_paper_case_i_example():
    """Paper 3.1 case i: adding s7 at k=6 > index 4 keeps the old current chain and copies l^m up to s7."""
    a = ["s1", "s2", "s4", "s5", "s7", "s8"]
    lm = ["s1", "s2", "s6", "s7", "s5"]
    cur = ["s1", "s3", "s2", "s4", "s5"]
    b = ChainSetBuilder([a, lm, cur], current=2)
    assert b.k == 6
    b.add("s7")
    assert b.chains() == [tuple(a), tuple(lm), tuple(cur), ("s1", "s2", "s6", "s7")]
    assert b.current == ["s1", "s2", "s6", "s7"]
    assert b.k == 5


@pytest.mark.parametrize("with_other_chain", [False, True])
def test_paper_case_iii_example(with_other_chain):
    """Paper 3.1 case iii: adding s7 at k=3 < index 4 truncates l^m and adds s1 s3 s7 s5."""
    other = [["s1", "s2", "s4", "s5", "s7", "s8"]] if with_other_chain else []
    lm = ["s1", "s2", "s6", "s7", "s5"]
    cur = ["s1", "s3"]
    b = ChainSetBuilder(other + [lm, cur], current=cur)
    assert b.k == 3
    b.add("s7")
    assert b.chains() == [tuple(c) for c in other] + [
        ("s1", "s2", "s6"),
        ("s1", "s3", "s7"),
        ("s1", "s3", "s7", "s5"),
    ]
    assert b.current == ["s1", "s3", "s7"]
    assert b.k == 4


def test_case_ii_appends_to_current():
    """Case ii (k == index): s is appended to the current chain and the other chains are untouched."""
    other = ["g", "a", "b", "s", "c"]
    b = ChainSetBuilder([other, ["g", "d", "e"]], current=1)
    b.add("s")
    assert b.chains() == [tuple(other), ("g", "d", "e", "s")]
    assert b.current == ["g", "d", "e", "s"] and b.k == 5


def test_case_1_new_state_appends():
    """Step (1): a state in no chain is appended at position k and k grows by one."""
    b = ChainSetBuilder()
    assert b.chains() == [()] and b.k == 1
    for i, s in enumerate(["g", "x", "y"], start=1):
        b.add(s)
        assert b.k == i + 1
    assert b.chains() == [("g", "x", "y")]


def test_ties_go_to_earliest_chain():
    """When s has the same smallest subscript in two chains, l^m is the earliest-created one."""
    first = ["g", "a", "s", "x"]
    second = ["g", "b", "s", "y"]
    b = ChainSetBuilder([first, second, ["g"]], current=2)
    b.add("s")  # k = 2 < index 3: case iii on the first chain
    assert b.chains() == [("g", "a"), tuple(second), ("g", "s"), ("g", "s", "x")]


def test_paper_three_state_loop():
    """Section 3's loop s1 s2 s1 s2 ... s3 collapses to the single loop-free chain s3 s2 s1."""
    traj = ["s1", "s2"] * 5 + ["s3"]
    assert single_chain_set(traj) == [("s3", "s2", "s1")]


# --------------------------------------------------------------------------------------
# Hand-worked trajectories (forward order, start first)
# --------------------------------------------------------------------------------------
HAND = [
    # trivial episodes
    ([], []),
    ([G], []),
    ([G, G], []),
    (["a", G], [(G, "a")]),
    (["a", "b", "c", G], [(G, "c", "b", "a")]),
    # self-loops vanish
    (["a", "a", "b", "b", "b", G, G], [(G, "b", "a")]),
    # case i: reversed G d b c b a; b seen at index 3 with k = 5
    (["a", "b", "c", "b", "d", G], [(G, "d", "b", "c"), (G, "d", "b", "a")]),
    # case i then iii with empty tail: c's route c-b-a-x-G is replaced by c-x-G
    (["c", "x", "c", "b", "a", "x", G], [(G, "x", "a", "b"), (G, "x", "c")]),
    # case i then iii with a tail: d keeps its edge to c, now via the shorter route
    (["c", "x", "d", "c", "b", "a", "x", G],
     [(G, "x", "a", "b"), (G, "x", "c"), (G, "x", "c", "d")]),
]


@pytest.mark.parametrize("traj,expected", HAND)
def test_hand_worked_trajectories(traj, expected):
    """single_chain_set gives the hand-worked set for small trajectories."""
    assert single_chain_set(traj) == expected


# --------------------------------------------------------------------------------------
# The fix to case iii: regression tests with the minimal counterexamples
# --------------------------------------------------------------------------------------
REPEAT_CX = [6, 5, 1, 5, 6, 3, 5, 4, 3, 2, 1, G]  # minimal: case iii builds G 1 5 6 5
COVER_CX = [6, 5, 1, 7, 5, 6, 3, 5, 4, 3, 2, 1, G]  # minimal: cutting at the repeat loses 7


def test_paper_as_written_repeats_a_state():
    """The paper's case iii, applied literally, yields the chain G 1 5 6 5 on the minimal counterexample."""
    assert (G, 1, 5, 6, 5) in _reference(REPEAT_CX, fix=False)


def test_case_iii_repeat_regression():
    """On the minimal counterexample the loop-erased case iii gives loop-free chains only."""
    assert single_chain_set(REPEAT_CX) == [(G, 1, 2, 3, 4), (G, 1, 2, 3), (G, 1, 5, 6), (G, 1, 5)]


def test_case_iii_cut_would_lose_a_state_regression():
    """Loop erasure keeps state 7 (and its move 7 -> 5), which a plain cut at the repeat would drop."""
    assert (G, 1, 5, 6, 5, 7) in _reference(COVER_CX, fix=False)
    assert single_chain_set(COVER_CX) == [
        (G, 1, 2, 3, 4), (G, 1, 2, 3), (G, 1, 5, 6), (G, 1, 5), (G, 1, 5, 7)]


def test_loop_erase_pieces():
    """loop_erase splits at each repeat and continues from the first occurrence."""
    assert loop_erase(["g", "a", "b"]) == [["g", "a", "b"]]
    assert loop_erase(["g", "a", "b", "c", "a", "d"]) == [["g", "a", "b", "c"], ["g", "a", "d"]]
    assert loop_erase(["g", "a", "b", "c", "b", "d", "a", "e"]) == [
        ["g", "a", "b", "c"], ["g", "a", "b", "d"], ["g", "a", "e"]]


# --------------------------------------------------------------------------------------
# Builder API
# --------------------------------------------------------------------------------------
def test_builder_current_is_a_copy_and_list_lookup():
    """current returns a copy; a current list not among the chains is appended as the newest chain."""
    b = ChainSetBuilder([["g", "a"]], current=["g", "b"])
    assert b.chains() == [("g", "a"), ("g", "b")]
    b.current.append("zzz")
    assert b.current == ["g", "b"] and b.k == 3
    b2 = ChainSetBuilder([["g", "a"], ["g", "b"]], current=["g", "a"])
    b2.add("c")
    assert b2.chains() == [("g", "a", "c"), ("g", "b")]


def test_builder_rejects_bad_input():
    """A chain with a repeated state, or a bad index, is refused."""
    with pytest.raises(ValueError):
        ChainSetBuilder([["g", "a", "g"]])
    with pytest.raises(IndexError):
        ChainSetBuilder([["g", "a"]], current=3)


# --------------------------------------------------------------------------------------
# Properties
# --------------------------------------------------------------------------------------
def _grid_walk(moves, start, goal, size):
    """Walk on a size x size grid (bumping a wall keeps the state) until the goal, then go straight there."""
    moves_d = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    x, y = start
    traj = [(x, y)]
    for mv in moves:
        if (x, y) == goal:
            return traj
        dx, dy = moves_d[mv]
        if 0 <= x + dx < size and 0 <= y + dy < size:
            x, y = x + dx, y + dy
        traj.append((x, y))
    while (x, y) != goal:
        if x != goal[0]:
            x += 1 if goal[0] > x else -1
        else:
            y += 1 if goal[1] > y else -1
        traj.append((x, y))
    return traj


cells = st.tuples(st.integers(0, 3), st.integers(0, 3))
grid_walks = st.builds(
    lambda moves, start, goal: _grid_walk(moves, start, goal, 4),
    st.lists(st.integers(0, 3), max_size=80), cells, cells,
)
# arbitrary sequences with loops; the last state may or may not occur earlier
sequences = st.lists(st.integers(0, 7), min_size=1, max_size=60)
# sequences ending at a distinct goal
goal_sequences = st.lists(st.integers(0, 6), max_size=60).map(lambda xs: xs + [99])
trajectories = st.one_of(grid_walks, sequences, goal_sequences)


def _check_properties(traj):
    chains = single_chain_set(traj)
    path = drop_self_loops(traj)
    moves = set(zip(path, path[1:]))
    if len(set(path)) < 2:
        assert chains == []
        return
    goal, start = path[-1], path[0]
    for c in chains:
        assert len(c) >= 2
        assert c[0] == goal
        assert len(set(c)) == len(c), c
        for later, earlier in zip(c, c[1:]):
            assert (earlier, later) in moves, (c, earlier, later)
    assert len(set(chains)) == len(chains)
    assert {s for c in chains for s in c} == set(path)
    if start != goal:
        assert any(c[-1] == start for c in chains)


@settings(max_examples=300, deadline=None)
@given(trajectories)
def test_chain_properties(traj):
    """Chains start at the goal, are loop-free, follow taken moves, cover every state, one reaches the start."""
    _check_properties(traj)


@settings(max_examples=200, deadline=None)
@given(trajectories)
def test_matches_literal_reference(traj):
    """The indexed builder gives exactly what a literal linear-search transcription of 3.1 gives."""
    assert single_chain_set(traj) == _reference(traj)


@settings(max_examples=100, deadline=None)
@given(trajectories)
def test_deterministic_and_input_type_free(traj):
    """Output is deterministic, accepts any iterable, and commutes with relabelling the states."""
    out = single_chain_set(traj)
    assert single_chain_set(list(traj)) == out
    assert single_chain_set(iter(traj)) == out
    labels = {s: f"state-{i}" for i, s in enumerate(dict.fromkeys(reversed(traj)))}
    relabelled = single_chain_set([labels[s] for s in traj])
    assert relabelled == [tuple(labels[s] for s in c) for c in out]


@settings(max_examples=100, deadline=None)
@given(trajectories)
def test_builder_step_invariants(traj):
    """After every add, k == len(current) + 1, current ends with the element just added, and no chain repeats a state."""
    b = ChainSetBuilder()
    for s in reversed(drop_self_loops(traj)):
        b.add(s)
        assert b.k == len(b.current) + 1
        assert b.current[-1] == s
        for c in b.chains():
            assert len(set(c)) == len(c)


# --------------------------------------------------------------------------------------
# The numba kernel used by the training loop (qpp.learn.chains.kernel) equals this module
# --------------------------------------------------------------------------------------
def _as_ints(traj):
    labels: dict = {}
    return [labels.setdefault(s, len(labels)) for s in traj]


def _kernel_chains(traj):
    from qpp.learn.chains.kernel import chain_set

    return [tuple(c.tolist()) for c in chain_set(np.asarray(traj, dtype=np.int64))]


@settings(max_examples=300, deadline=None)
@given(trajectories)
def test_numba_chain_set_equals_single_chain_set(traj):
    """The kernel gives exactly single_chain_set's chains, in its order (states relabelled as ints)."""
    ints = _as_ints(traj)
    assert _kernel_chains(ints) == single_chain_set(ints)


@pytest.mark.parametrize("traj", [
    [6, 5, 1, 5, 6, 3, 5, 4, 3, 2, 1, 99],  # the case iii repeat (module docstring)
    [6, 5, 1, 7, 5, 6, 3, 5, 4, 3, 2, 1, 99],  # where a cut would lose state 7
    [], [3], [3, 3], [1, 2, 1, 2, 3],
], ids=str)
def test_numba_chain_set_on_the_documented_cases(traj):
    assert _kernel_chains(traj) == single_chain_set(traj)


def _random_walk(seed, steps, side):
    """A random walk of 4 moves on an empty side x side grid from cell 0 (a move off the grid stays)."""
    rng = np.random.default_rng(seed)
    x = y = 0
    traj = [0]
    for move in rng.integers(0, 4, steps):
        dx, dy = ((1, 0), (-1, 0), (0, 1), (0, -1))[move]
        if 0 <= x + dx < side and 0 <= y + dy < side:
            x, y = x + dx, y + dy
        traj.append(x * side + y)
    return traj


@pytest.mark.parametrize("seed", range(3))
def test_numba_chain_set_on_long_random_walks(seed):
    """5000-step walks on a 20 x 20 grid (hundreds of chains, many case i and iii)."""
    traj = _random_walk(seed, 5000, 20)
    expected = single_chain_set(traj)
    assert len(expected) > 500
    assert _kernel_chains(traj) == expected


def test_numba_chain_set_refuses_negative_states():
    from qpp.learn.chains.kernel import chain_set

    with pytest.raises(ValueError, match=">= 0"):
        chain_set([0, -1, 2])


# --------------------------------------------------------------------------------------
# The share-set's kernels (qpp.learn.pieces.share_set): an episode's chains straight from its trajectory, and
# the store's identity check, against single_chain_set and a dict of tuples
# --------------------------------------------------------------------------------------
def _walk_tables():
    from qpp.config import algorithm_config
    from qpp.env import build_env
    from qpp.maps import parse_layout

    return build_env(parse_layout("S...\n.#..\n....\n...G", name="walks"), algorithm_config())


def _walk(tables, rng, n):
    s = tables.start
    traj = [s]
    for a in rng.integers(0, tables.n_actions, n):
        s = int(tables.next_state[s, a])
        traj.append(s)  # a collision repeats the state: a self-loop
    return traj


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.lists(st.integers(1, 60), min_size=1, max_size=6))
def test_share_set_from_episode_chains_equals_a_dict_of_single_chain_sets(seed, lengths):
    """Episodes fed to the share-set through `episode_chains` + `add_forest` leave it holding exactly the distinct
    chains of 2+ states of their single_chain_sets, first seen first, with each state's chain count, each
    chain's actions and the start-goal chains counted."""
    from qpp.learn.chains import episode_chains
    from qpp.learn.pieces.share_set import ChainStore

    t = _walk_tables()
    rng = np.random.default_rng(seed)
    store = ChainStore(t.next_state, t.start)
    expected: dict[tuple, None] = {}
    for n in lengths:
        traj = _walk(t, rng, n)
        before = len(expected)
        for chain in single_chain_set(traj):
            if len(chain) >= 2:
                expected.setdefault(chain, None)
        forest = episode_chains(np.asarray(traj + [0] * 3, dtype=np.int64), len(traj))
        assert store.add_forest(*forest) == len(expected) - before
    chains = list(expected)
    states, actions, offsets = store.arrays()
    assert len(store) == len(chains) and store.total_length == sum(map(len, chains))
    assert [tuple(states[offsets[c]: offsets[c + 1]].tolist()) for c in range(len(store))] == chains
    for c, chain in enumerate(chains):
        acts = actions[offsets[c]: offsets[c + 1]].tolist()
        assert acts[0] == -1
        assert all(t.next_state[chain[i], acts[i]] == chain[i - 1] for i in range(1, len(chain)))
    holding = np.zeros(t.n_states, dtype=np.int64)
    for chain in chains:
        holding[list(chain)] += 1
    assert store.holding.tolist() == holding.tolist()
    assert store.n_joining == sum(chain[-1] == t.start for chain in chains)


def test_share_set_identity_check_compares_states_not_hashes():
    """A chain whose hash equals a stored chain's (forced here) but whose states differ is not found; an equal one is."""
    from qpp.learn.pieces.share_set import ChainStore, _chain_hash, _find

    t = _walk_tables()
    store = ChainStore(t.next_state, t.start)
    stored = np.array([5, 4, 0], dtype=np.int64)
    other = np.array([5, 1, 0], dtype=np.int64)
    assert store.add([stored]) == 1
    h = _chain_hash(stored, 0, 3)
    args = (store._slots, store._hashes, store._states, store._offsets)
    assert _find(*args, stored, 0, 3, h)[0] == 0
    assert _find(*args, other, 0, 3, h)[0] == -1
    assert store.add([other, stored, other]) == 1 and len(store) == 2


def test_share_set_grows_its_table_and_arrays():
    """Thousands of distinct chains (the table rehashed and the arrays grown many times) are all kept, once."""
    from qpp.learn.pieces.share_set import ChainStore

    t = _walk_tables()
    rng = np.random.default_rng(0)
    store = ChainStore(t.next_state, t.start)
    seen: dict[tuple, None] = {}
    for _ in range(300):
        traj = _walk(t, rng, 200)
        chains = [c for c in single_chain_set(traj) if len(c) >= 2]
        for c in chains:
            seen.setdefault(c, None)
        store.add([np.array(c) for c in chains] * 2)
    assert len(seen) > 1000
    states, _, offsets = store.arrays()
    assert [tuple(states[offsets[c]: offsets[c + 1]].tolist()) for c in range(len(store))] == list(seen)


@pytest.mark.parametrize("seed", range(2))
def test_episode_chains_hold_case_i_copies_once(seed):
    """A long walk's chain forest stores far fewer states than its chains hold (case i's copies of l^m's prefix
    are read from the chain they copy) and writes every chain out as single_chain_set has it."""
    from qpp.learn.chains.kernel import _forest_chains, episode_chains

    traj = _random_walk(seed, 20_000, 30)
    forest = episode_chains(np.asarray(traj, dtype=np.int64), len(traj))
    states, start, length, parent, pre = forest
    assert states.shape[0] < length.sum() / 4
    assert (parent < np.arange(len(parent))).all() and (pre[parent < 0] == 0).all() and (pre[parent >= 0] > 0).all()
    flat, offsets = _forest_chains(*forest)
    chains = [tuple(flat[offsets[c]: offsets[c + 1]].tolist()) for c in range(len(length))]
    kept = list(dict.fromkeys(c for c in chains if len(c) >= 2))
    assert kept == single_chain_set(traj)
