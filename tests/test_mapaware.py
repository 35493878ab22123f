"""Value iteration on the environment tables and the map-aware switches:
hand-computed values, the BFS optimum under Eq. 11, the corridor where Eq. 9-10's optimum never reaches the goal,
geodesic distance fields, and the policy invariance of potential-based shaping (Ng, Harada and Russell 1999)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import compose_config
from omegaconf import OmegaConf

from qpp.config import ConfigError, algorithm_config, check_ranges
from qpp.env import build_env, distances_by, distances_to
from qpp.learn import train
from qpp.learn.pieces.potential_field import initial_q, obstacle_distance, potential
from qpp.learn.pieces.subtargets import subtarget_field
from qpp.maps import load_map, parse_layout, random_map
from qpp.maps import SQRT2, astar_octile, bfs
from qpp.mdp import policy_path, value_iteration
from qpp.planning import distance_field

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
ENV1 = load_map(OmegaConf.load(CONF / "map" / "env1.yaml"))
MAZE = load_map(OmegaConf.load(CONF / "map" / "maze-32-32-2.yaml"))  # scenario line 5 of the packaged .scen
R_ON = {"distance_reward": {"enabled": True}}
SHAPED = {"distance_reward": {"enabled": True, "form": "shaping"}}

# A corridor: start and goal side by side across a wall 31 cells deep; the only way round passes row 32, where
# the straight-line distance to the goal is >= 29.4 = C_gamma / k_gamma, so Eq. 10's gamma is 0 there.
CORRIDOR = parse_layout("S#G\n" + ".#.\n" * 31 + "...", name="corridor")


def solve(grid, overrides=None):
    tables = build_env(grid, algorithm_config(overrides))
    vi = value_iteration(tables)
    return tables, vi, policy_path(tables, vi.policy)


def chain_tables(gamma: float, n: int = 3):
    """A 1 x n chain S . ... G as bare tables: actions 0 = left, 1 = right; Eq. 11 rewards; constant gamma."""
    nxt = np.array([[max(s - 1, 0), min(s + 1, n - 1)] for s in range(n)], dtype=np.int64)
    reward = np.where(nxt == n - 1, 10.0, np.where(nxt == np.arange(n)[:, None], -2.0, -1.0))
    return SimpleNamespace(next_state=nxt, reward=reward, gamma=np.full(n, gamma), free=np.ones(n, bool),
                           start=0, goal=n - 1)


# ---- value iteration --------------------------------------------------------------------------------------

def test_vi_values_on_a_chain_by_hand_eq11_and_eq9_10():
    """1 x 4 chain S..G: V = 10, -1 + .95 * 10, ... under Eq. 11; and Eq. 9-10's rewards and discounts by hand."""
    grid = parse_layout("S..G", name="chain")
    _, vi, (path, reached) = solve(grid)
    assert vi.values[2] == pytest.approx(10.0, abs=1e-9)
    assert vi.values[1] == pytest.approx(-1 + 0.95 * 10, abs=1e-9)
    assert vi.values[0] == pytest.approx(-1 + 0.95 * (-1 + 0.95 * 10), abs=1e-9)
    assert vi.values[3] == 0.0 and vi.policy[3] == -1
    assert reached and path == [0, 1, 2, 3]
    assert vi.policy[0] == 1  # right
    # Eq. 9-10: r = -0.5 d(s_new), gamma(s_new) = 0.98 - d(s_new) / 30; d(cell 1) = 2, d(cell 2) = 1
    _, vi, _ = solve(grid, R_ON)
    v2 = 10.0
    v1 = -0.5 * 1 + (0.98 - 1 / 30) * v2
    v0 = -0.5 * 2 + (0.98 - 2 / 30) * v1
    assert vi.values[1:3] == pytest.approx([v1, v2], abs=1e-9)
    assert vi.values[0] == pytest.approx(v0, abs=1e-9)


def test_vi_gamma_zero_sees_only_the_next_reward():
    """gamma = 0: V(s) is the best immediate reward (10 next to the goal, -1 elsewhere); the iteration stops."""
    vi = value_iteration(chain_tables(0.0, n=4))
    assert vi.values.tolist() == [-1.0, -1.0, 10.0, 0.0]
    assert vi.iterations <= 3


def test_vi_negative_gamma_by_hand_and_divergence_refused():
    """gamma = -0.5 on S.G: V(1) = 10, V(0) = max(-1 - 5, -2 - V(0) / 2) = -4/3 (collide forever); |gamma| >= 1 raises."""
    t = chain_tables(-0.5)
    vi = value_iteration(t)
    assert vi.values[1] == pytest.approx(10.0, abs=1e-9)
    assert vi.values[0] == pytest.approx(-4.0 / 3.0, abs=1e-9)
    assert vi.policy[0] == 0  # into the border: the negative discount makes staying worth more than arriving
    assert policy_path(t, vi.policy) == ([0], False)
    with pytest.raises(ValueError, match="did not converge"):
        value_iteration(chain_tables(-2.0), max_iter=500)


HAND_3X4 = parse_layout("S...\n.##.\n...G", name="hand")


def test_vi_policy_on_a_hand_worked_3x4_map_is_the_bfs_path():
    """S... / .##. / ...G: two 5-move routes; V(S) = -(1 + .95 + .95^2 + .95^3) + 10 * .95^4; right wins the tie."""
    tables, vi, (path, reached) = solve(HAND_3X4)
    assert reached and len(path) - 1 == bfs(HAND_3X4).steps == 5
    assert [HAND_3X4.cell(s) for s in path] == [(0, 0), (0, 1), (0, 2), (0, 3), (1, 3), (2, 3)]
    assert vi.values[tables.start] == pytest.approx(-(1 + 0.95 + 0.95**2 + 0.95**3) + 10 * 0.95**4, abs=1e-9)
    assert vi.q[tables.start, 1] == pytest.approx(vi.q[tables.start, 2], abs=1e-12)  # right and down tie


@pytest.mark.parametrize("grid", [ENV1, MAZE, HAND_3X4], ids=lambda g: g.name)
def test_vi_path_under_eq11_has_the_bfs_length(grid):
    """Under Eq. 11 the optimal policy from the start reaches the goal in exactly the BFS number of moves."""
    _, vi, (path, reached) = solve(grid)
    assert reached
    assert len(path) - 1 == bfs(grid).steps
    nxt = build_env(grid, algorithm_config()).next_state
    assert all(b in nxt[a] for a, b in zip(path, path[1:]))  # every step is a move of the map


def test_eq9_10_optimum_never_reaches_the_goal_behind_a_wall():
    """The design break (docs/readings.md §4 R): on the corridor, Eq. 9-10's optimal policy does not reach the goal; Eq. 11's
    and geodesic Eq. 9-10's do, on the BFS path."""
    _, _, (path, reached) = solve(CORRIDOR, R_ON)
    assert not reached
    assert max(CORRIDOR.cell(s)[0] for s in path) < 32  # it never takes the way round
    for overrides in (None, {"distance_reward": {"enabled": True, "metric": "geodesic"}}):
        _, _, (path, reached) = solve(CORRIDOR, overrides)
        assert reached and len(path) - 1 == bfs(CORRIDOR).steps == 66


def test_solve_cli_exit_codes():
    """`python -m pipelines.maps solve`: 0 when the optimum reaches the goal, 1 when it does not, 2 with one line on bad input."""
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "pipelines.maps", "solve", *args], capture_output=True, text=True,
                              cwd=ROOT, timeout=120)

    ok = cli("env1")
    assert ok.returncode == 0 and "reaches the goal in 38 moves" in ok.stdout and "optimum 38" in ok.stdout
    broken = cli("maze-32-32-2", "--algorithm", "sspfq")
    assert broken.returncode == 1 and "does NOT reach the goal" in broken.stdout
    fixed = cli("maze-32-32-2", "--algorithm", "sspfq", "--set", "algorithm.distance_reward.metric=geodesic")
    assert fixed.returncode == 0, fixed.stdout + fixed.stderr
    bad = cli("env1", "--set", "algorithm.distance_reward.metric=manhattan")
    assert bad.returncode == 2 and bad.stderr.startswith("error: ") and bad.stderr.count("\n") == 1
    assert "algorithm.distance_reward.metric" in bad.stderr and "Traceback" not in bad.stderr


# ---- geodesic distance fields -----------------------------------------------------------------------------

def test_distance_field_by_hand():
    """S#. / ..G: around the wall; blocked cells are inf; a diagonal costs its weight, no corner cutting."""
    grid = parse_layout("S#.\n..G", name="t")
    d = distance_field(grid, grid.goal)
    assert d.reshape(2, 3).tolist() == [[3.0, math.inf, 1.0], [2.0, 1.0, 0.0]]
    g8 = parse_layout("S..\n..G", name="t", moves=8)
    assert distance_field(g8, g8.goal, diagonal_cost=SQRT2)[0] == pytest.approx(1.0 + SQRT2)
    assert distance_field(g8, g8.goal)[0] == 2.0  # unit diagonals: fewest moves
    g8b = parse_layout("S#\n.G", name="t", moves=8)
    assert distance_field(g8b, g8b.goal)[0] == 2.0  # the diagonal would cut the wall's corner


@settings(max_examples=25, deadline=None)
@given(size=st.integers(4, 14), density=st.floats(0.0, 0.35), seed=st.integers(0, 10_000), moves=st.sampled_from([4, 8]))
def test_distance_field_matches_the_planners_and_bellman(size, density, seed, moves):
    """d(start) equals BFS steps (4 moves) or octile A* length (8 moves), and d(s) = min over moves of cost + d(s')."""
    grid = random_map(size, density, seed, moves=moves)
    cost = 1.0 if moves == 4 else SQRT2
    d = distance_field(grid, grid.goal, diagonal_cost=cost)
    ref = bfs(grid).steps if moves == 4 else astar_octile(grid).length
    assert d[grid.index(grid.start)] == pytest.approx(ref, abs=1e-9)
    for s in np.flatnonzero(np.isfinite(d)):
        cell = grid.cell(int(s))
        if cell == grid.goal:
            continue
        best = min(d[grid.index(grid.step(cell, a))] + (cost if all(grid.actions[a]) else 1.0)
                   for a in range(grid.n_actions) if grid.step(cell, a) != cell)
        assert d[s] == pytest.approx(best, abs=1e-9)


def test_geodesic_distances_fill_unreachable_cells_finitely():
    """Cells cut off from the target get 1 + the largest finite distance (farther than every reachable cell)."""
    grid = parse_layout("S.#.\n..#.\n..#G\n....", name="t")
    walled = parse_layout("S.#.\n..##\n...G", name="t")  # (0,3) is cut off
    d = distances_by(walled, walled.goal, "geodesic")
    finite = distance_field(walled, walled.goal)
    cut = walled.index((0, 3))
    assert np.isinf(finite[cut]) and d[cut] == 1.0 + np.max(finite[np.isfinite(finite)])
    assert np.all(np.isfinite(d))
    assert np.array_equal(distances_by(grid, grid.goal, "euclidean"), distances_to(grid, grid.goal))


def test_geodesic_r_and_p_use_the_map_distance():
    """metric=geodesic: Eq. 9's reward is -k_d times the map distance, Eq. 10's gamma follows it, P's attraction too."""
    grid = parse_layout("S#G\n.#.\n...", name="t")
    d = distance_field(grid, grid.goal)  # S is 6 moves from G, 2 cells in a straight line
    t = build_env(grid, algorithm_config({"distance_reward": {"enabled": True, "metric": "geodesic"}}))
    down = 2
    s = grid.index((0, 0))
    assert t.reward[s, down] == pytest.approx(-0.5 * d[grid.index((1, 0))])
    assert t.gamma[s] == pytest.approx(0.98 - 6 / 30)
    cfg = algorithm_config({"apf": {"enabled": True, "metric": "geodesic"}}).apf
    q = initial_q(cfg, t)
    expected = potential(cfg, d, obstacle_distance(np.asarray(grid.blocked)))
    assert q[s].tolist() == [pytest.approx(expected[s])] * 4
    assert q[s, 0] == pytest.approx(40 - 36 / 30 - 6 * (1 / 1 - 1 / 3))  # d = 6, m = 2; the wall 1 away
    euclid = initial_q(algorithm_config({"apf": {"enabled": True}}).apf, t)
    assert euclid[s, 0] == pytest.approx(40 - 4 / 30 - 4)


def test_geodesic_subtarget_field_moves_along_the_map():
    """Eq. 6-7 with the geodesic field: S.. / .#. / ..G, sub-target (1, 2); from (1, 0) both ways round lead closer."""
    grid = parse_layout("S..\n.#.\n..G", name="t")
    tables = build_env(grid, algorithm_config())
    sub = grid.index((1, 2))
    Qe, Qg = np.zeros((tables.n_states, 4)), np.zeros((tables.n_states, 4))
    subtarget_field(Qe, tables, sub, 40.0)
    changed = subtarget_field(Qg, tables, sub, 40.0, "geodesic")
    up, right, down = 0, 1, 2
    p = -40.0 / 3.0  # D = geodesic d(start, sub) = 3: (0,0) -> (0,1) -> (0,2) -> (1,2)
    s10 = grid.index((1, 0))  # geodesic d 4: up to (0,0) (d 3) and down to (2,0) (d 3, round the bottom)
    assert Qg[s10, up] == pytest.approx(40 + p * 4) and Qg[s10, down] == pytest.approx(40 + p * 4)
    assert Qg[grid.index((0, 1)), right] == pytest.approx(40 + p * 2)
    assert Qg[grid.index((0, 2)), down] == pytest.approx(40 + p * 1)
    assert changed == 5  # (0,0) right (+0), (0,1) right, (0,2) down, (1,0) up and down
    assert Qe[s10].tolist() == [0.0] * 4  # straight line: (1,0) is 2 from the sub-target, no move gets closer


# ---- potential-based shaping ------------------------------------------------------------------------------

@pytest.mark.parametrize("grid", [ENV1, MAZE], ids=lambda g: g.name)
@pytest.mark.parametrize("metric", ["euclidean", "geodesic"])
def test_shaping_keeps_the_optimal_path(grid, metric):
    """Ng-Harada-Russell: VI on shaped and unshaped tables gives the same greedy path (same length, same cells)."""
    _, vi0, (path0, ok0) = solve(grid)
    shaped = {"distance_reward": {"enabled": True, "form": "shaping", "metric": metric, "k_phi": 2.0}}
    t, vi1, (path1, ok1) = solve(grid, shaped)
    assert ok0 and ok1 and path1 == path0
    phi = -2.0 * distances_by(grid, grid.goal, metric)
    live = t.free.copy()
    live[t.goal] = False
    assert np.allclose(vi1.values[live], vi0.values[live] - phi[live], atol=1e-8)  # V' = V - Phi
    assert not np.allclose(t.reward, build_env(grid, algorithm_config()).reward)  # the rewards did change


def test_shaping_reward_by_hand():
    """r' = r + gamma Phi(s') - Phi(s), Phi = -k_phi d: S..G, k_phi 1: right from S is -1 + .95 * -2 + 3."""
    grid = parse_layout("S..G", name="chain")
    t = build_env(grid, algorithm_config(SHAPED))
    assert t.reward[0, 1] == pytest.approx(-1 + 0.95 * -2 + 3)
    assert t.reward[2, 1] == pytest.approx(10 + 0 + 1)  # into the goal: Phi(goal) = 0
    assert t.reward[0, 3] == pytest.approx(-2 + 0.95 * -3 + 3)  # collision: s' = s
    assert np.all(t.gamma == 0.95)


def test_new_switches_are_range_checked():
    """A bad metric or form, or a negative k_phi, is one ConfigError naming the key."""
    for overrides, key in (({"distance_reward": {"metric": "l1"}}, "algorithm.distance_reward.metric"),
                           ({"apf": {"metric": "l1"}}, "algorithm.apf.metric"),
                           ({"distance_reward": {"form": "x"}}, "algorithm.distance_reward.form"),
                           ({"distance_reward": {"k_phi": -1.0}}, "algorithm.distance_reward.k_phi")):
        with pytest.raises(ConfigError, match=key):
            check_ranges(algorithm_config(overrides))


def test_map_aware_switches_change_the_run():
    """The switch-off equivalences are not vacuous: geodesic R, geodesic P/PT and shaping each change sspfq's Q table."""
    def q_table(*extra):
        algo = compose_config(["algorithm=sspfq", *extra]).algorithm
        return train(algo, ENV1, seed=5, train_cfg={"max_episodes": 30}, convergence_cfg={"stop": False}).q_table

    base = q_table()
    for extra in ("algorithm.distance_reward.metric=geodesic", "algorithm.apf.metric=geodesic",
                  "algorithm.distance_reward.form=shaping"):
        assert not np.array_equal(base, q_table(extra)), extra


def test_geodesic_distance_follows_the_maps_diagonal_cost():
    """8 moves: the geodesic d counts a diagonal as 1 (map.diagonal_cost 1) or sqrt 2 (sqrt2), as the planner scores."""
    import dataclasses

    grid = parse_layout("S..\n...\n..G", name="t", moves=8)
    assert distances_by(grid, grid.goal, "geodesic")[0] == 2.0
    octile = dataclasses.replace(grid, diagonal_cost="sqrt2")
    assert distances_by(octile, octile.goal, "geodesic")[0] == pytest.approx(2 * SQRT2)


def test_solve_finds_the_installed_configs_from_any_folder_or_a_given_one(tmp_path):
    """`solve` composes from the app's installed configs (pkg://pipelines.conf), wherever it runs; ``--conf DIR``
    takes another folder, and a folder without config.yaml is a one-line error, exit 2."""
    import subprocess
    import sys

    from conftest import CONF_DIR

    def solve(*args):
        return subprocess.run([sys.executable, "-m", "pipelines.maps", "solve", "env1", *args], cwd=tmp_path,
                              capture_output=True, text=True, timeout=300)

    for proc in (solve(), solve("--conf", str(CONF_DIR))):
        assert proc.returncode == 0 and "reaches the goal in 38 moves" in proc.stdout, proc.stderr
    bad = solve("--conf", str(tmp_path))
    assert bad.returncode == 2 and bad.stderr.strip() == f"error: --conf {tmp_path}: not a folder of qpp configs (no config.yaml)"
