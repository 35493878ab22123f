"""docs/readings.md §2's three convergence criteria: hand-worked sequences, the kernel against a plain-Python reference
(on synthetic and on recorded greedy paths), and the stop rule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from omegaconf import OmegaConf

from qpp.config import algorithm_config
from qpp.learn import convergence, train, warmup
from qpp.learn.convergence import METRIC_OCTILE, METRIC_STEPS
from qpp.learn.core import greedy_path
from qpp.learn.reference import convergence_python
from qpp.maps import load_map, parse_layout, path_length

ENV1 = OmegaConf.load("conf/map/env1.yaml")

# paths on a 3 x 3 grid (state = 3 r + c), start 0, goal 8; the optimum is 4 moves
A = [0, 1, 2, 5, 8]
B = [0, 3, 6, 7, 8]  # as long as A, another route
LONG = [0, 1, 2, 5, 4, 7, 8]  # 6 moves: not optimal
MISS = None


def observe_all(seq, patience, width=3, metric=METRIC_STEPS, optimal=4.0):
    """Feed the greedy paths `seq` (None: a miss) to the kernel; returns (state, costs)."""
    conv = convergence.new_state()
    prev = np.zeros(64, dtype=np.int64)
    costs = []
    for e, path in enumerate(seq, start=1):
        if path is None:
            buf, ok = np.array([0, 1], dtype=np.int64), False
        else:
            buf, ok = np.array(path, dtype=np.int64), True
        costs.append(convergence.observe(buf, len(buf), ok, prev, conv, e, patience, width, metric, optimal))
    return conv, costs


def e_stars(conv):
    return {c: convergence.e_star(conv, i) for i, c in enumerate(convergence.CRITERIA)}


def test_a_miss_breaks_every_streak():
    """Patience 3: good, miss, good, good has not converged (not at episode 1); one more good converges at 3."""
    conv, costs = observe_all([A, MISS, A, A], patience=3)
    assert e_stars(conv) == {"length": None, "identical": None, "optimal": None}
    assert costs[0] == 4.0 and math.isnan(costs[1])
    conv, _ = observe_all([A, MISS, A, A, A], patience=3)
    assert e_stars(conv) == {"length": 3, "identical": 3, "optimal": 3}


def test_equal_length_different_paths_converge_in_length_not_identity():
    """Alternating two routes of equal length: length (and optimal) converge at 1, identical never."""
    conv, _ = observe_all([A, B] * 6, patience=3)
    assert e_stars(conv) == {"length": 1, "identical": None, "optimal": 1}
    assert not convergence.stopped(conv)
    conv, _ = observe_all([A, B] * 6 + [B, B], patience=3)  # B, B, B from episode 12
    assert e_stars(conv) == {"length": 1, "identical": 12, "optimal": 1}
    assert convergence.stopped(conv)


def test_stable_non_optimal_path_leaves_optimal_censored():
    """A stable 6-move path (the optimum is 4): length and identical converge, optimal is censored."""
    conv, costs = observe_all([LONG] * 5, patience=3)
    assert e_stars(conv) == {"length": 1, "identical": 1, "optimal": None}
    assert costs == [6.0] * 5 and convergence.stopped(conv)
    # a non-optimal path breaks only the optimal streak; a change of length breaks length's
    conv, _ = observe_all([A, A, LONG, A, A, A, A], patience=3)
    assert e_stars(conv) == {"length": 4, "identical": 4, "optimal": 4}
    conv, _ = observe_all([A, B, A, LONG, LONG, LONG], patience=3)
    assert e_stars(conv) == {"length": 1, "identical": 4, "optimal": 1}


# on a 4 x 4 grid (state = 4 r + c) from (0, 0) to (2, 2): four moves either way, octile 4 vs 2 + 2 sqrt 2
STRAIGHT4 = [0, 1, 2, 6, 10]
DIAGONAL2 = [0, 5, 8, 9, 10]  # (0,0) -> (1,1) -> (2,0) -> (2,1) -> (2,2): two diagonals, two straight


def test_length_follows_the_metric():
    """Four straight moves and a four-move path with two diagonals: equal in steps, not in octile length."""
    seq = [STRAIGHT4, DIAGONAL2] * 3
    conv, costs = observe_all(seq, patience=3, width=4, metric=METRIC_STEPS, optimal=4.0)
    assert e_stars(conv)["length"] == 1 and costs == [4.0] * 6
    conv, costs = observe_all(seq, patience=3, width=4, metric=METRIC_OCTILE, optimal=4.0)
    assert e_stars(conv)["length"] is None
    assert costs[:2] == [4.0, 2 + 2 * math.sqrt(2)]


POOL = [A, B, LONG, [0, 3, 4, 5, 8], [0, 1, 4, 7, 8], MISS]


def cost_of(metric, width):
    def cost(cells):
        if metric == METRIC_OCTILE:
            return path_length([divmod(s, width) for s in cells])
        return len(cells) - 1
    return cost


@settings(max_examples=300, deadline=None)
@given(picks=st.lists(st.integers(0, len(POOL) - 1), max_size=30), patience=st.integers(1, 5),
       metric=st.sampled_from([METRIC_STEPS, METRIC_OCTILE]))
def test_kernel_equals_python_reference_on_sequences(picks, patience, metric):
    """The streak kernel and the window reference agree on every criterion for any sequence of greedy paths."""
    seq = [POOL[i] for i in picks]
    conv, costs = observe_all(seq, patience, metric=metric)
    ref = convergence_python([(p or [], p is not None) for p in seq], patience, cost_of(metric, 3), 4.0)
    assert e_stars(conv) == ref
    assert [c if p is not None else None for c, p in zip(costs, seq)] == [
        float(cost_of(metric, 3)(p)) if p is not None else None for p in seq]


@pytest.mark.parametrize("moves, cost", [(4, "1"), (8, "1"), (8, "sqrt2")])
def test_kernel_equals_python_reference_on_recorded_greedy_paths(monkeypatch, moves, cost):
    """ssq on env1: the e* of each criterion equal the reference applied to the greedy paths recorded after
    every episode (the chain presets call convergence.judge from Python, so it can be watched)."""
    warmup()  # compile the kernels first: numba reads convergence.judge when it compiles run_block
    recorded = []
    original = convergence.judge

    def watch(cv, Q, next_state, start, goal, max_steps, episode):
        n, ok = greedy_path(Q, next_state, start, goal, max_steps, cv.path_buf)
        recorded.append((cv.path_buf[:n].tolist(), bool(ok)))
        return original(cv, Q, next_state, start, goal, max_steps, episode)

    monkeypatch.setattr(convergence, "judge", watch)
    grid = load_map({**OmegaConf.to_container(ENV1), "moves": moves, "diagonal_cost": cost})
    algo = algorithm_config({"chains": {"enabled": True, "share": True}, "learning_rate": {"schedule": "paper"}})
    res = train(algo, grid, seed=5, train_cfg={"max_episodes": 120}, convergence_cfg={"stop": False, "patience": 5})
    assert len(recorded) == res.n_episodes == 120
    metric, optimal = (METRIC_OCTILE if cost == "sqrt2" else METRIC_STEPS), res.optimal_length
    ref = convergence_python(recorded, 5, cost_of(metric, grid.W), optimal)
    assert res.e_star == ref
    assert ref["length"] is not None  # the recorded sequence does exercise the rules
    costs = [cost_of(metric, grid.W)(p) if ok else math.nan for p, ok in recorded]
    assert np.array_equal(res.episodes["greedy_path_length"], np.array(costs), equal_nan=True)


def test_stop_rule_waits_for_length_and_identical():
    """Training stops K-1 episodes after identical's e* (identical implies length, so length's e* is no later);
    criterion picks the headline only; stop=false trains on and reports the same e* of every criterion."""
    grid = load_map(ENV1)
    algo = algorithm_config()
    runs = {c: train(algo, grid, seed=0, convergence_cfg={"criterion": c}) for c in convergence.CRITERIA}
    res = runs["length"]
    e = res.e_star
    assert e["length"] is not None and e["identical"] is not None and e["length"] <= e["identical"]
    assert res.n_episodes == e["identical"] + 10 - 1
    for c, run in runs.items():
        assert run.e_star == e and run.episodes_to_convergence == e[c] and run.converged == (e[c] is not None)
        assert np.array_equal(run.q_table, res.q_table)
    full = train(algo, grid, seed=0, train_cfg={"max_episodes": res.n_episodes + 200},
                 convergence_cfg={"stop": False})
    assert full.n_episodes == res.n_episodes + 200 and full.e_star == e
    summary = res.summary()
    for c in convergence.CRITERIA:
        assert summary[f"episodes_to_convergence_{c}"] == e[c] and summary[f"converged_{c}"] == int(e[c] is not None)
    assert summary["episodes_to_convergence"] == e["length"]


def test_censored_criteria_are_none_in_the_summary():
    """A run cut at max_episodes reports every criterion censored: e* None, converged 0."""
    grid = load_map(ENV1)
    summary = train(algorithm_config(), grid, seed=0, train_cfg={"max_episodes": 5}).summary()
    for c in convergence.CRITERIA:
        assert summary[f"episodes_to_convergence_{c}"] is None and summary[f"converged_{c}"] == 0


def test_optimal_is_scored_but_never_stops_a_run():
    """On a corridor the greedy path is optimal as soon as it reaches the goal, so optimal and length converge
    together; a criterion of 'optimal' does not change when the run stops."""
    grid = parse_layout("S....G", name="corridor6")
    a = train(algorithm_config(), grid, seed=1, convergence_cfg={"criterion": "optimal", "patience": 4})
    b = train(algorithm_config(), grid, seed=1, convergence_cfg={"criterion": "length", "patience": 4})
    assert a.e_star == b.e_star and a.e_star["optimal"] == a.e_star["length"] is not None
    assert a.n_episodes == b.n_episodes == a.e_star["identical"] + 3
