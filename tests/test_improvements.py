"""Every switch of the paper: bitwise equivalences with its base variant, hand-worked formula values (Eq. 1-10),
the presets converging, and the classical baselines' textbook behaviour on Sutton & Barto's Dyna maze."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from qpp.config import algorithm_config, register_configs
from qpp.env import build_env
from qpp.learn import train
from qpp.learn.core import alloc_update, for_episode
from qpp.learn.pieces.backtracking import backtrack_sweep
from qpp.learn.pieces.dyna2 import search
from qpp.learn.pieces.learning_rate import learning_rate
from qpp.learn.pieces.pathnum import epsilon_for
from qpp.learn.pieces.potential_field import initial_q, potential
from qpp.learn.pieces.share_set import ChainStore, sq_update
from qpp.learn.pieces.subtargets import bonus_table, find_subtargets, subtarget_field
from qpp.maps import load_map, parse_layout

CONF = str(Path(__file__).resolve().parents[1] / "conf")
PRESETS = ["q", "q_pathnum", "scbq", "sq", "ssq", "ssq_sub", "sspfq", "dyna_q", "dyna_sspfq",
           "dynaq_classic", "prioritized_sweeping", "watkins_q_lambda", "sspfq_geo", "dyna_sspfq_geo"]
ENV1 = load_map(OmegaConf.load(Path(CONF) / "map" / "env1.yaml"))
SHORT = {"max_episodes": 60}


def update(tables, lr, eps=0.0):
    """The update (``qpp.learn.core.Update``) of plain Q-learning on `tables` with learning rate lr and epsilon eps."""
    return for_episode(alloc_update(tables, algorithm_config()), lr, eps)


def preset(name: str, *overrides: str):
    """The algorithm node of a preset composed by Hydra, with command-line style overrides."""
    register_configs()
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("config", overrides=[f"algorithm={name}", *overrides])
    return cfg.algorithm


def same_run(a, b) -> None:
    assert np.array_equal(a.q_table, b.q_table)
    for key in ("steps", "return", "epsilon", "learning_rate", "greedy_path_length"):
        assert np.array_equal(a.episodes[key], b.episodes[key], equal_nan=True), key


def run(algo, grid=ENV1, seed=0, **train_cfg):
    return train(algo, grid, seed=seed, train_cfg={**SHORT, **train_cfg}, convergence_cfg={"stop": False})


# ---- equivalences: each switch turned off gives exactly its base variant ----------------------------------

@pytest.mark.parametrize(
    "variant, off, base",
    [
        ("scbq", ["algorithm.backtrack.enabled=false"], ("q", ["algorithm.learning_rate.schedule=paper"])),
        ("sq", ["algorithm.chains.enabled=false"], ("q", ["algorithm.learning_rate.schedule=paper"])),
        ("ssq_sub", ["algorithm.subtargets.enabled=false"], ("ssq", [])),
        ("ssq_sub", ["algorithm.subtargets.value_th=1.01"], ("ssq", [])),
        ("sspfq", ["algorithm.subtargets.potential=false", "algorithm.apf.enabled=false",
                   "algorithm.epsilon.schedule=inverse", "algorithm.distance_reward.enabled=false"], ("ssq_sub", [])),
        ("sspfq", ["algorithm.subtargets.potential=true", "algorithm.apf.C_sc=0"],
         ("sspfq", ["algorithm.subtargets.potential=false", "algorithm.apf.C_sc=0"])),
        ("dyna_q", ["algorithm.dyna2.rollouts=0"], ("q", [])),
        ("dyna_sspfq", ["algorithm.dyna2.rollouts=0"], ("sspfq", [])),
        ("dyna_sspfq", ["algorithm.dyna2.depth=0"], ("sspfq", [])),
        ("dynaq_classic", ["algorithm.model.n=0"], ("q", [])),
        ("q_pathnum", ["algorithm.epsilon.n_min=0", "algorithm.epsilon.n_max=100000", "algorithm.epsilon.initial=0.2"],
         ("q", ["algorithm.epsilon.schedule=constant", "algorithm.epsilon.initial=0.2"])),
        ("q", ["algorithm.apf.enabled=true", "algorithm.apf.C_sc=0", "algorithm.apf.p_f=0", "algorithm.apf.p_r=0"],
         ("q", [])),
        ("ssq", ["algorithm.chains.share=false"], ("sq", [])),
        ("q", ["algorithm.distance_reward.enabled=true", "algorithm.distance_reward.form=shaping",
               "algorithm.distance_reward.k_phi=0"], ("q", [])),
        ("sspfq_geo", ["algorithm.distance_reward.metric=euclidean", "algorithm.apf.metric=euclidean",
                       "algorithm.epsilon.schedule=pathnum"], ("sspfq", [])),
        ("dyna_sspfq_geo", ["algorithm.distance_reward.metric=euclidean", "algorithm.apf.metric=euclidean",
                            "algorithm.epsilon.schedule=pathnum"], ("dyna_sspfq", [])),
    ],
    ids=lambda x: x if isinstance(x, str) else None,
)
def test_switch_off_equals_base_variant(variant, off, base):
    """A variant with its switch turned off reproduces its base variant bit for bit on the same seed."""
    a = run(preset(variant, *off), seed=5)
    b = run(preset(base[0], *base[1]), seed=5)
    same_run(a, b)


def test_switches_change_the_run():
    """The equivalence tests are not vacuous: each switch on its own changes the Q table."""
    base = run(preset("q", "algorithm.learning_rate.schedule=paper"), seed=5)
    for variant in ("scbq", "sq", "ssq", "dyna_q"):
        other = run(preset(variant, "algorithm.learning_rate.schedule=paper"), seed=5)
        assert not np.array_equal(base.q_table, other.q_table), variant


# ---- hand-worked values of each formula ---------------------------------------------------------------------

def test_eq1_learning_rate():
    """Eq. 1: lambda = lambda_a / episode^(1/5); 0.35 / 32^(1/5) = 0.175; constant alpha otherwise."""
    algo = algorithm_config()
    paper = OmegaConf.merge(algo.learning_rate, {"schedule": "paper"})
    assert learning_rate(paper, 0.3, 32) == pytest.approx(0.175)
    assert learning_rate(paper, 0.3, 1) == pytest.approx(0.35)
    assert learning_rate(algo.learning_rate, 0.3, 32) == 0.3


def test_eq2_eq3_subtargets_and_bonus():
    """Eq. 2: value = chains holding s / chains; >= 0.9 is a sub-target (not start/goal). Eq. 3: 1 / d^(1/10)."""
    cfg = algorithm_config().subtargets
    holding = np.array([10, 9, 8, 10, 10])  # start=0, goal=4
    free = np.ones(5, dtype=bool)
    mask = find_subtargets(cfg, holding, 10, start=0, goal=4, free=free)
    assert mask.tolist() == [False, True, False, True, False]
    dist = np.array([5.0, 1024.0, 3.0, 1.0, 0.0])
    bonus = bonus_table(cfg, mask, dist)
    assert bonus[1] == pytest.approx(0.5) and bonus[3] == pytest.approx(1.0) and bonus[2] == 0.0


def test_eq4_eq5_potential_field():
    """Eq. 4-5 (signs docs/readings.md §4 P): U = 40 - d^2/30 - 6 (1/d_o - 1/3) near an obstacle, 40 - d^2/30 far away."""
    cfg = algorithm_config().apf
    u = potential(cfg, np.array([3.0, 6.0]), np.array([1.0, 5.0]))
    assert u[0] == pytest.approx(40 - 9 / 30 - 6 * (1 - 1 / 3))
    assert u[1] == pytest.approx(40 - 36 / 30)
    grid = parse_layout("S.#\n...\n..G", name="t")
    tables = build_env(grid, algorithm_config())
    q = initial_q(cfg, tables)
    s = grid.index((0, 1))  # d_goal = sqrt(5), d_obstacle = 1
    assert np.allclose(q[s], 40 - 5 / 30 - 6 * (1 - 1 / 3))
    succ = initial_q(OmegaConf.merge(cfg, {"per": "successor"}), tables)
    assert succ[s, 2] == pytest.approx(q[grid.index((1, 1)), 0])  # down leads to (1, 1)
    assert q[grid.index((0, 2))].tolist() == [0.0] * 4  # blocked cell stays finite


def test_eq6_eq7_subtarget_field():
    """Eq. 6-7: in the start-sub rectangle, actions moving closer get C_sc + p d, p = -C_sc / D."""
    grid = parse_layout("S...\n....\n...G", name="t")
    tables = build_env(grid, algorithm_config())
    Q = np.zeros((tables.n_states, tables.n_actions))
    sub = grid.index((0, 2))
    changed = subtarget_field(Q, tables, sub, 40.0)
    right = 1
    assert Q[grid.index((0, 0)), right] == pytest.approx(40 - 20 * 2)  # D = 2, d = 2 -> 0
    assert Q[grid.index((0, 1)), right] == pytest.approx(40 - 20 * 1)
    assert Q[grid.index((0, 1)), 3] == 0.0  # left moves away
    assert Q[grid.index((1, 1))].tolist() == [0.0] * 4  # outside the rectangle
    assert changed == 2


def test_eq8_path_number_epsilon():
    """Eq. 8: below n_min raise by step (n_min - n); at n_max or more lower by step e / f_e; between: unchanged."""
    cfg = OmegaConf.merge(algorithm_config().epsilon, {"schedule": "pathnum"})
    assert epsilon_for(cfg, 5, 0.5, 4, 4) == pytest.approx(0.8)
    assert epsilon_for(cfg, 101, 0.5, 60, 100) == pytest.approx(0.4)
    assert epsilon_for(cfg, 101, 0.5, 30, 100) == 0.5
    assert epsilon_for(cfg, 2, 0.9, 0, 1) == 1.0
    assert epsilon_for(cfg, 2000, 0.01, 60, 1999) == 0.0


def test_eq9_eq10_distance_reward_and_discount():
    """Eq. 9-10: r = -k_d d(s_new, goal) (-1 more on a collision), gamma = 0.98 - d / 30; goal reward stays +10."""
    grid = parse_layout("S...G", name="t")
    algo = algorithm_config({"distance_reward": {"enabled": True}})
    t = build_env(grid, algo)
    right, left = 1, 3
    assert t.reward[0, right] == pytest.approx(-0.5 * 3)
    assert t.reward[0, left] == pytest.approx(-0.5 * 4 - 1)
    assert t.reward[3, right] == 10.0
    assert t.gamma[1] == pytest.approx(0.98 - 3 / 30)
    plain = build_env(grid, algorithm_config())
    assert plain.reward[0, right] == -1 and plain.reward[0, left] == -2 and np.all(plain.gamma == 0.95)


def test_backtracking_sweep_hand_worked():
    """B (2.1): the sweep updates k = t-1 .. 0 from the goal outward with the memory's rewards."""
    grid = parse_layout("S.G", name="t")
    t = build_env(grid, algorithm_config())
    Q = np.zeros((t.n_states, t.n_actions))
    traj_s = np.array([0, 1, 2]); traj_a = np.array([1, 1]); traj_r = np.array([-1.0, 10.0])
    Q[1, 1] = 0.5 * 10  # the one-step update of the last step, lr 0.5
    assert backtrack_sweep(Q, update(t, 0.5), traj_s, traj_a, traj_r, 1) == 1
    assert Q[0, 1] == pytest.approx(0.5 * (-1 + 0.95 * 5))


def test_sq_update_hand_worked():
    """C (3.2): each chain pair (later, earlier) gets the backup from the goal outward."""
    grid = parse_layout("S.G", name="t")
    t = build_env(grid, algorithm_config())
    Q = np.zeros((t.n_states, t.n_actions))
    store = ChainStore(t.next_state, t.start)
    assert store.add([(2, 1, 0), (2, 1, 0)]) == 1 and len(store) == 1 and store.n_joining == 1
    states, actions, offsets = store.arrays()
    assert actions.tolist() == [-1, 1, 1]
    obs = t.reward.copy()
    assert sq_update(Q, update(t, 0.5), states, actions, offsets, 0, 1, obs) == 2
    assert Q[1, 1] == pytest.approx(5.0)
    assert Q[0, 1] == pytest.approx(0.5 * (-1 + 0.95 * 5.0))


def test_sq_update_bootstraps_each_pair_from_its_later_state_on_a_four_state_chain():
    """C (3.2) on S..G, chain (3, 2, 1, 0), goal outward at lr 0.5: Q(2, right) = 0.5 * 10 = 5, Q(1, right) =
    0.5 (-1 + 0.95 * 5) = 1.875, Q(0, right) = 0.5 (-1 + 0.95 * 1.875); bootstrapping from the earlier side
    (the state farther from the goal) would give Q(1, right) = 0.5 (-1 + 0) instead."""
    grid = parse_layout("S..G", name="t4")
    t = build_env(grid, algorithm_config())
    Q = np.zeros((t.n_states, t.n_actions))
    store = ChainStore(t.next_state, t.start)
    assert store.add([(3, 2, 1, 0)]) == 1
    states, actions, offsets = store.arrays()
    assert sq_update(Q, update(t, 0.5), states, actions, offsets, 0, 1, t.reward.copy()) == 3
    right = 1
    assert Q[2, right] == pytest.approx(5.0) and Q[1, right] == pytest.approx(1.875)
    assert Q[0, right] == pytest.approx(0.5 * (-1 + 0.95 * 1.875))
    assert np.count_nonzero(Q) == 3


def _sq_pair_by_pair(Q, u, states, actions, offsets, obs_reward):
    """The SQ sweep as Algorithm 3.1 states it: `q_update` on every pair, goal outward, chain after chain."""
    from qpp.learn.core import q_update

    for c in range(len(offsets) - 1):
        for j in range(offsets[c] + 1, offsets[c + 1]):
            q_update(Q, u, int(states[j]), int(actions[j]), int(states[j - 1]), obs_reward[states[j], actions[j]])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n_chains=st.integers(1, 30), values=st.sampled_from(["ties", "spread"]))
def test_sq_sweep_equals_q_update_pair_by_pair_bit_for_bit(seed, n_chains, values):
    """The SQ sweep's kernel, which keeps each row's maximum instead of scanning the row at every pair, leaves the
    same Q table, to the last bit, as `q_update` applied pair by pair: on random chains (repeated pairs, chains
    sharing states) of a 5 x 5 map, from Q tables full of ties and signed zeros, or of spread values, with rewards
    of both signs and the goal inside chains."""
    rng = np.random.default_rng(seed)
    grid = parse_layout("S....\n.....\n..#..\n.....\n....G", name="t5")
    t = build_env(grid, algorithm_config())
    chains = []
    for _ in range(n_chains):  # random walks on the map's moves, consecutive repeats dropped
        s = int(rng.integers(t.n_states))
        walk = [s]
        for _ in range(int(rng.integers(1, 12))):
            s2 = int(t.next_state[s, rng.integers(t.n_actions)])
            if s2 != walk[-1]:
                walk.append(s2)
            s = s2
        if len(walk) >= 2:
            chains.append(walk[::-1])
    if not chains:
        return
    store = ChainStore(t.next_state, t.start, unique=False)
    store.add(chains)
    states, actions, offsets = store.arrays()
    if values == "ties":
        Q0 = rng.choice([0.0, -0.0, 1.0, -1.0, 2.5], size=(t.n_states, t.n_actions))
    else:
        Q0 = rng.normal(0, 3, size=(t.n_states, t.n_actions))
    obs = rng.choice([-1.0, 0.0, -0.0, 10.0, 0.3], size=(t.n_states, t.n_actions))
    u = update(t, float(rng.choice([0.1, 0.5, 1.0])))
    fast, slow = Q0.copy(), Q0.copy()
    assert sq_update(fast, u, states, actions, offsets, 0, len(store), obs) == len(states) - len(store)
    _sq_pair_by_pair(slow, u, states, actions, offsets, obs)
    assert fast.tobytes() == slow.tobytes()


def test_dyna2_search_updates_in_the_known_model():
    """D (6.1): one rollout of depth 1 from the cell next to the goal makes exactly one simulated update."""
    grid = parse_layout("S.G", name="t")
    t = build_env(grid, algorithm_config())
    Q = np.zeros((t.n_states, t.n_actions))
    Q[1] = [0, 1, 0, 0]  # greedy: right, to the goal
    n = search(Q, update(t, 0.5), t.next_state, t.reward, 1, 1, 1, np.random.default_rng(0))
    assert n == 1 and Q[1, 1] == pytest.approx(1 + 0.5 * (10 - 1))


def test_run_records_chain_library_and_subtargets():
    """Chain variants record share-set size and total length per episode; T finds sub-targets on env1."""
    res = run(preset("sspfq"), seed=0, max_episodes=40)
    size = res.episodes["share_set_size"]
    assert size[-1] == res.share_set_size > 0 and np.all(np.diff(size) >= 0)
    assert res.share_set_length >= 2 * res.share_set_size
    assert res.q_updates > res.env_steps  # chains update many more Q values than steps
    found = [train(preset("ssq_sub"), ENV1, seed=s).subtargets for s in range(3)]
    assert any(found)
    assert all(ENV1.start not in subs and ENV1.goal not in subs for subs in found)


# ---- presets converge -----------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", PRESETS)
def test_preset_converges_on_env1(name):
    """Every preset converges on env1 within max_episodes for three seeds."""
    algo = preset(name)
    for seed in range(3):
        res = train(algo, ENV1, seed=seed)
        assert res.converged and res.reached_goal, (name, seed)


R_TRAPPED = pytest.mark.xfail(
    strict=True,
    reason="proven: on this scenario the optimal policy of Eq. 9-10's MDP (switch R) does not reach the goal "
           "(value iteration, `python -m pipelines.maps solve maze-32-32-2 --algorithm sspfq`; report section 'Where the "
           "paper's design breaks'), so no learner of that reward converges",
)
MOVINGAI_CASES = [
    pytest.param(name, map_name, marks=R_TRAPPED if (map_name == "maze-32-32-2" and name in ("sspfq", "dyna_sspfq"))
                 else ())
    for map_name in ("empty-8-8", "maze-32-32-2", "room-32-32-4") for name in PRESETS
]


@pytest.mark.slow
@pytest.mark.parametrize("name, map_name", MOVINGAI_CASES)
def test_preset_converges_on_movingai(name, map_name):
    """Every preset converges on the three Moving AI maps (their default scenario) for two seeds."""
    grid = load_map(OmegaConf.load(Path(CONF) / "map" / f"{map_name}.yaml"))
    algo = preset(name)
    for seed in range(2):
        res = train(algo, grid, seed=seed)
        assert res.converged and res.reached_goal, (name, map_name, seed)


# ---- classical baselines on Sutton & Barto's Dyna maze ---------------------------------------------------------

DYNA_MAZE = "\n".join([
    ".......#G",
    "..#....#.",
    "S.#....#.",
    "..#......",
    ".....#...",
    ".........",
])
TEXTBOOK = ["algorithm.alpha=0.1", "algorithm.gamma=0.95", "algorithm.epsilon.schedule=constant",
            "algorithm.epsilon.initial=0.1", "algorithm.rewards.move=0", "algorithm.rewards.collide=0",
            "algorithm.rewards.goal=1"]


def planning_profile(name, n, seeds=range(8)):
    """(mean steps per episode over episodes 2-10, median first episode whose greedy path is <= 16 steps)."""
    grid = parse_layout(DYNA_MAZE, name="dyna_maze")
    algo = preset(name, *TEXTBOOK, f"algorithm.model.n={n}")
    steps, first = [], []
    for seed in seeds:
        res = train(algo, grid, seed=seed, train_cfg={"max_episodes": 100, "max_steps": 4000},
                    convergence_cfg={"stop": False})
        steps.append(res.episodes["steps"][1:10].mean())
        short = np.flatnonzero(res.episodes["greedy_path_length"] <= 16)
        first.append(short[0] + 1 if len(short) else np.inf)
    return float(np.mean(steps)), float(np.median(first))


def test_dyna_maze_is_the_book_maze():
    """The maze is Sutton & Barto's (6 x 9, start (2,0), goal (0,8)) with its shortest path of 14 steps."""
    from qpp.maps import shortest_path

    grid = parse_layout(DYNA_MAZE, name="dyna_maze")
    assert (grid.H, grid.W, grid.start, grid.goal) == (6, 9, (2, 0), (0, 8))
    assert shortest_path(grid).steps == 14


@pytest.mark.parametrize("name", ["dynaq_classic", "prioritized_sweeping"])
def test_more_planning_fewer_episodes_on_dyna_maze(name):
    """Textbook behaviour (S&B Fig. 8.2): more planning steps, fewer steps per episode and fewer episodes to a
    short path; the 0-planning-step baseline is one-step Q-learning (Dyna-Q with n = 0)."""
    steps0, first0 = planning_profile("dynaq_classic", 0)
    steps5, first5 = planning_profile(name, 5)
    steps50, first50 = planning_profile(name, 50)
    assert steps50 < steps5 < steps0
    assert first50 < first5 and first50 < first0


def test_watkins_traces_learn_faster_than_one_step_on_dyna_maze():
    """Watkins's Q(lambda) with lambda 0.9 needs fewer episodes than one-step Q-learning (lambda 0)."""
    grid = parse_layout(DYNA_MAZE, name="dyna_maze")

    def mean_episodes(lam):
        algo = preset("watkins_q_lambda", *TEXTBOOK, f"algorithm.traces.lam={lam}")
        return np.mean([train(algo, grid, seed=s, train_cfg={"max_episodes": 400}).episodes_to_convergence
                        for s in range(8)])

    assert mean_episodes(0.9) < mean_episodes(0.0)
