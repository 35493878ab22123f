"""The readings of docs/readings.md §8 as switches: epsilon.mid, epsilon.count, distance_reward.gamma_clip,
map.diagonal_cost.

Each: hand-worked values, the default equal to the reading main had (bit for bit), and the alternative
doing what §8 says.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from qpp.config import ConfigError, algorithm_config, check_ranges, register_configs
from qpp.env import build_env, distances_to
from qpp.learn import loop, train
from qpp.learn.pieces import pathnum, share_set
from qpp.learn.pieces.pathnum import path_number_update
from qpp.learn.convergence import METRIC_OCTILE, METRIC_STEPS
from qpp.maps import PACKAGED_MAPS, MapError, load_map, parse_layout, read_scen
from qpp.maps import SQRT2, astar_octile, fewest_moves, path_length
from qpp.planning import scored_plan

CONF = Path(__file__).resolve().parents[1] / "conf"
ENV1_CFG = OmegaConf.to_container(OmegaConf.load(CONF / "map" / "env1.yaml"))
ENV1 = load_map(ENV1_CFG)
MAZE_CFG = OmegaConf.to_container(OmegaConf.load(CONF / "map" / "maze-32-32-2.yaml"))


def preset(name: str, *overrides: str):
    register_configs()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("config", overrides=[f"algorithm={name}", *overrides]).algorithm


def same_run(a, b) -> None:
    assert np.array_equal(a.q_table, b.q_table)
    for key in a.episodes:
        assert np.array_equal(a.episodes[key], b.episodes[key], equal_nan=True), key
    assert a.e_star == b.e_star


def run(algo, grid=ENV1, seed=5, episodes=80):
    return train(algo, grid, seed=seed, train_cfg={"max_episodes": episodes}, convergence_cfg={"stop": False})


# ---- E between n_min and n_max: epsilon.mid ------------------------------------------------------------------

def test_eq8_mid_band_hold_or_inverse_hand_worked():
    """Between n_min (10) and n_max (50): hold keeps epsilon; inverse sets initial / (e + 1) for the next
    episode, from which Eq. 8's steps then go on (raise below n_min, lower at n_max or more)."""
    hold = algorithm_config({"epsilon": {"schedule": "pathnum"}}).epsilon
    inverse = algorithm_config({"epsilon": {"schedule": "pathnum", "mid": "inverse"}}).epsilon
    assert hold.mid == "hold"  # the reading of docs/readings.md §4 E is the default
    assert path_number_update(hold, 1.0, 20, 9) == 1.0
    assert path_number_update(inverse, 1.0, 20, 9) == pytest.approx(1 / 10)
    assert path_number_update(inverse, 0.1, 60, 10) == pytest.approx(0.1 - 0.05 * 10 / 50)
    assert path_number_update(inverse, 0.1, 5, 3) == pytest.approx(0.1 + 0.05 * 5)
    half = algorithm_config({"epsilon": {"schedule": "pathnum", "mid": "inverse", "initial": 0.5}}).epsilon
    assert path_number_update(half, 1.0, 10, 4) == pytest.approx(0.5 / 5)  # n = n_min is inside the band


def test_mid_inverse_follows_the_baseline_schedule_inside_the_band(monkeypatch):
    """In a run, the episode after one that ends with n in [n_min, n_max) has epsilon initial / episode."""
    seen = []
    real = pathnum.path_number_update

    def watch(cfg, previous, n_paths, episode):
        seen.append((episode, n_paths))
        return real(cfg, previous, n_paths, episode)

    monkeypatch.setattr(pathnum, "path_number_update", watch)
    res = run(preset("q_pathnum", "algorithm.epsilon.mid=inverse"), episodes=150)
    eps = res.episodes["epsilon"]
    inside = [(e, n) for e, n in seen if 10 <= n < 50 and e < len(eps)]  # after the last episode: no next one
    assert inside, "the run never had n inside the band"
    for e, _ in inside:
        assert eps[e] == 1.0 / (e + 1)  # eps[e] is episode e + 1's
    hold = run(preset("q_pathnum"), episodes=150)
    assert not np.array_equal(hold.episodes["epsilon"], eps)


def test_mid_is_void_without_a_band():
    """n_min = n_max leaves no band: inverse and hold give the same run bit for bit."""
    same_run(run(preset("q_pathnum", "algorithm.epsilon.mid=inverse", "algorithm.epsilon.n_max=10")),
             run(preset("q_pathnum", "algorithm.epsilon.n_max=10")))


# ---- E's count: epsilon.count --------------------------------------------------------------------------------

LADDER = parse_layout("S....\n.###.\n.....\n.###.\n....G", name="ladder")
"""Four simple routes from S to G: after a few goal-reaching episodes no walk brings a new start-goal chain."""


@pytest.mark.parametrize("count", ["chains", "episodes"])
@pytest.mark.parametrize("grid", [ENV1, LADDER], ids=["env1", "ladder"])
def test_count_is_chains_or_contributing_episodes(monkeypatch, count, grid):
    """n passed to Eq. 8 after each episode equals an independent count over the episodes' chain sets:
    distinct start-goal chains so far, or goal-reaching episodes that brought a new one."""
    from qpp.learn.chains import chain_set

    sets, ns = [], []
    real_chains, real_update = share_set.episode_chains, pathnum.path_number_update

    def chains(traj, n):  # the loop's chains of each goal-reaching episode, recorded as chain_set gives them
        sets.append([tuple(int(s) for s in c) for c in chain_set(traj[:n])])
        return real_chains(traj, n)

    def update(cfg, previous, n_paths, episode):
        ns.append((episode, n_paths))
        return real_update(cfg, previous, n_paths, episode)

    monkeypatch.setattr(share_set, "episode_chains", chains)
    monkeypatch.setattr(pathnum, "path_number_update", update)
    res = run(preset("q_pathnum", f"algorithm.epsilon.count={count}"), grid=grid, episodes=120)
    reached = np.flatnonzero(res.episodes["reached_goal"])  # 0-based episodes whose chain sets were recorded
    assert len(sets) == len(reached)
    start = grid.index(grid.start)
    joining, contributing, expected = set(), 0, {}
    by_episode = dict(zip((int(i) + 1 for i in reached), sets))
    for e in range(1, res.n_episodes + 1):  # n after every episode, the last one's too
        new = {c for c in by_episode.get(e, []) if c[-1] == start} - joining
        joining |= new
        contributing += bool(new)
        expected[e] = len(joining) if count == "chains" else contributing
    assert dict(ns) == expected
    if grid is ENV1:
        assert contributing < len(joining)  # walks that revisit the start yield several chains: the counts differ
    else:
        assert contributing < len(reached)  # most goal-reaching episodes bring no new start-goal chain


# ---- R's gamma clip: distance_reward.gamma_clip --------------------------------------------------------------

def test_gamma_clip_on_a_maze_where_d_exceeds_29_cells():
    """maze-32-32-2 (goal (1, 5)): 111 free cells lie beyond C_gamma / k_gamma = 29.4 cells. Clipped gamma is
    in [0, 1]; unclipped it is Eq. 10 as printed, 0.98 - d / 30, negative there."""
    grid = load_map(MAZE_CFG)
    d = distances_to(grid, grid.goal)
    free = ~grid.blocked.ravel()
    far = free & (d > 0.98 * 30)
    assert far.sum() == 111
    clipped = build_env(grid, algorithm_config({"distance_reward": {"enabled": True}}))
    printed = build_env(grid, algorithm_config({"distance_reward": {"enabled": True, "gamma_clip": False}}))
    assert np.all(clipped.gamma >= 0) and np.all(clipped.gamma[far] == 0)
    assert np.all(printed.gamma[far] < 0)
    assert np.allclose(printed.gamma, 0.98 - d / 30, rtol=0, atol=1e-12)
    cell = grid.index((31, 31)) if free[grid.index((31, 31))] else int(np.flatnonzero(far)[-1])
    assert printed.gamma[cell] == pytest.approx(0.98 - d[cell] / 30) and printed.gamma[cell] < 0
    near = d <= 0.98 * 30
    assert np.array_equal(clipped.gamma[near], printed.gamma[near])
    assert np.array_equal(clipped.reward, printed.reward)


def test_gamma_clip_is_void_on_env1():
    """env1's farthest cell is 26.9 cells from the goal (< 29.4): sspfq with and without the clip is one run."""
    assert distances_to(ENV1, ENV1.goal).max() < 0.98 * 30
    same_run(run(preset("sspfq", "algorithm.distance_reward.gamma_clip=false"), episodes=40),
             run(preset("sspfq"), episodes=40))


# ---- 8 moves: map.diagonal_cost ------------------------------------------------------------------------------

# Fewest moves: 7, (0,0) diagonally down to (2,2), along row 2, up through (1,6): 4 straight + 3 diagonal
# = 4 + 3 sqrt 2 = 8.24. The octile optimum: 8 straight moves along rows 0 and 1 (length 8), since
# (0,2)->(1,3) and (0,4)->(1,5) would cut the corners of the blocked (1,3) and (0,5).
DETOUR = "S....#G\n...#...\n.......\n"


def detour(cost: str):
    return load_map({"layout": DETOUR, "moves": 8, "diagonal_cost": cost, "name": "detour"})


def test_fewest_moves_and_octile_optima_differ_on_a_hand_worked_map():
    """scored_plan: the fewest-moves BFS (7 moves, octile 4 + 3 sqrt 2) with cost 1; octile A* (8) with sqrt2."""
    moves = scored_plan(detour("1"))
    octile = scored_plan(detour("sqrt2"))
    assert moves.steps == 7 and moves.length == pytest.approx(4 + 3 * SQRT2)
    assert octile.steps == 8 and octile.length == 8.0
    assert moves.path == fewest_moves(detour("1")).path and octile.path == astar_octile(detour("1")).path


@pytest.mark.parametrize("cost, steps, length", [("1", 7, 7.0), ("sqrt2", 8, 8.0)])
def test_runs_are_scored_in_the_chosen_metric(cost, steps, length):
    """Q-learning (epsilon 0.5, long enough for Q to settle) on the detour map learns the optimum of its reward
    and is scored in the same metric: cost 1 (-1 a move) gives a 7-move path, optimal among fewest moves;
    sqrt2 (-sqrt 2 a diagonal) the 8-long straight path."""
    algo = algorithm_config({"epsilon": {"schedule": "constant", "initial": 0.5}})
    res = train(algo, detour(cost), seed=0, train_cfg={"max_episodes": 1500}, convergence_cfg={"stop": False})
    assert res.converged and res.reached_goal
    assert res.optimal_length == length and res.path_steps == steps and res.path_length == pytest.approx(length)
    assert res.path_optimal and res.e_star["optimal"] is not None
    assert res.summary()["path_over_optimal"] == pytest.approx(1.0)
    assert res.path_length == pytest.approx(path_length(res.path) if cost == "sqrt2" else len(res.path) - 1)


def test_diagonal_cost_scales_only_the_move_reward():
    """sqrt2: a free diagonal move earns -sqrt 2, a straight one -1, collisions -2, the goal +10; cost 1 gives
    Eq. 11's table (main's reward) with every move -1."""
    grid, one = detour("sqrt2"), detour("1")
    scaled, plain = build_env(grid, algorithm_config()), build_env(one, algorithm_config())
    diagonal = np.array([dr != 0 and dc != 0 for dr, dc in grid.actions])
    goal_entry = plain.next_state == plain.goal
    expected_plain = np.where(goal_entry, 10.0, np.where(plain.collide, -2.0, -1.0))
    assert np.array_equal(plain.reward, expected_plain)
    moved = ~plain.collide & ~goal_entry
    assert np.array_equal(scaled.reward[moved & diagonal], np.full((moved & diagonal).sum(), -SQRT2))
    assert np.array_equal(scaled.reward[~(moved & diagonal)], plain.reward[~(moved & diagonal)])


def test_diagonal_cost_has_no_effect_with_4_moves():
    """On env1 (4 moves) sqrt2 gives the same tables and the same run as cost 1."""
    grid = load_map({**ENV1_CFG, "diagonal_cost": "sqrt2"})
    assert grid.diagonal_cost == "sqrt2" and ENV1.diagonal_cost == "1"
    assert np.array_equal(build_env(grid, algorithm_config()).reward, build_env(ENV1, algorithm_config()).reward)
    same_run(run(algorithm_config(), grid, episodes=60), run(algorithm_config(), ENV1, episodes=60))


def test_scenario_optimum_is_kept_for_octile_scoring_only():
    """A .scen line's octile length is the optimum with sqrt2; with cost 1 the fewest-moves BFS is."""
    cfg = {**MAZE_CFG, "moves": 8}
    octile, moves = load_map({**cfg, "diagonal_cost": "sqrt2"}), load_map(cfg)
    sc = read_scen(PACKAGED_MAPS / MAZE_CFG["scen"])[MAZE_CFG["scen_index"]]
    metric, optimum = loop.scoring(octile)
    assert metric == METRIC_OCTILE and optimum == pytest.approx(sc.optimal_length, abs=1e-6)
    metric, optimum = loop.scoring(moves)
    assert metric == METRIC_STEPS and optimum == fewest_moves(moves).steps <= astar_octile(moves).steps


def test_fewest_moves_equals_a_relaxation_of_all_8_moves():
    """fewest_moves agrees with a fixed-point relaxation (dist = 1 + min over moves) on maze-32-32-2 pairs."""
    grid = load_map({**MAZE_CFG, "moves": 8})
    tables = build_env(grid, algorithm_config())
    free = np.flatnonzero(~grid.blocked.ravel())
    dist = np.full(grid.n_cells, np.inf)
    dist[tables.goal] = 0.0
    while True:
        new = np.minimum(dist, 1.0 + np.where(tables.collide, np.inf, dist[tables.next_state]).min(axis=1))
        new[tables.goal] = 0.0
        if np.array_equal(new, dist):
            break
        dist = new
    for s in free[:: max(1, len(free) // 25)]:
        plan = fewest_moves(grid.with_start_goal(grid.cell(int(s)), grid.goal))
        assert plan.steps == dist[s]
        assert all(b in {grid.step(a, k) for k in range(8)} for a, b in zip(plan.path, plan.path[1:]))


@pytest.mark.parametrize("key, value", [("map.diagonal_cost", "2"), ("map.diagonal_cost", "octile"),
                                        ("algorithm.epsilon.mid", "never"), ("algorithm.epsilon.count", "paths")])
def test_bad_reading_values_name_their_key(key, value):
    """A reading outside its choices is one ConfigError line naming the key; a bad cost given to a map too."""
    register_configs()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose("config", overrides=[f"{key}={value}"])
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")) as err:
        check_ranges(cfg.algorithm, cfg.train, cfg.convergence, cfg.map)
    assert "\n" not in str(err.value)
    if key == "map.diagonal_cost":
        with pytest.raises(MapError, match="diagonal_cost"):
            load_map({**ENV1_CFG, "diagonal_cost": value})


def test_gamma_clip_must_be_a_boolean():
    values = OmegaConf.to_container(algorithm_config())
    values["distance_reward"]["gamma_clip"] = "no"
    with pytest.raises(ConfigError, match="gamma_clip"):
        check_ranges(OmegaConf.create(values))
