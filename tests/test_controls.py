"""The controls of a comparison across information classes: the planner's expansions, the oracle's distance field,
acting on the immediate reward alone, and the one-step memoriser preset. Worked by hand on tiny maps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import compose_config
from qpp.config import algorithm_config
from qpp.controls import field_control, greedy_on_reward, planner_control
from qpp.env import build_env
from qpp.maps import astar_octile, bfs, parse_layout

WALLED = "S..\n.#.\n..G"
"""3 x 3, the centre blocked: start top left, goal bottom right (4 moves: 4 steps; 8 moves: no corner cutting)."""


def test_bfs_counts_the_states_it_expanded_before_taking_the_goal():
    """BFS on WALLED (up, right, down, left): S, (0,1), (1,0), (0,2), (2,0), (1,2), (2,1) expanded, then the goal."""
    route = bfs(parse_layout(WALLED, name="walled"))
    assert route.steps == 4 and route.expanded == 7


def test_bfs_on_a_corridor_expands_every_cell_before_the_goal():
    """S.G: the start and the middle cell are expanded; the goal is taken, not expanded."""
    assert bfs(parse_layout("S.G", name="corridor")).expanded == 2


def test_astar_counts_its_closed_states_when_it_takes_the_goal():
    """Octile A* on WALLED with 8 moves (no diagonal past the blocked centre): S, then (0,1) and (1,0) (f = 3 + (sqrt 2 - 1)),
    then (0,2), (2,0), (1,2), (2,1) (f = 4, in insertion order) are closed before the goal is taken."""
    route = astar_octile(parse_layout(WALLED, name="walled", moves=8))
    assert route.steps == 4 and route.expanded == 7


def test_astar_on_an_open_map_expands_only_the_diagonal():
    """On an open 3 x 3 map A*'s octile heuristic is exact on the diagonal: S and the centre, then the goal."""
    assert astar_octile(parse_layout("S..\n...\n..G", name="open", moves=8)).expanded == 2


def test_expansions_are_not_part_of_a_routes_equality():
    """Two routes of the same path found by different searches compare equal whatever their work."""
    grid = parse_layout("S..\n...\n..G", name="open")
    a = bfs(grid)
    assert a == type(a)(path=a.path, steps=a.steps, length=a.length, expanded=a.expanded + 5)


def test_the_planner_control_is_the_scored_search_with_its_work():
    """planner_control: the scored optimum (4 moves: BFS), its expansions, a positive wall time."""
    cost = planner_control(parse_layout(WALLED, name="walled"), repeats=2)
    assert (cost.length, cost.expansions) == (4.0, 7) and 0 < cost.seconds < 10


def test_the_field_control_settles_every_state_that_reaches_the_goal():
    """field_control on WALLED plus an unreachable pocket: 8 states settled, the start at distance 4."""
    grid = parse_layout("S..#.\n.#.##\n..G..", name="pocket")  # (0, 4) is cut off
    cost = field_control(grid, repeats=1)
    assert cost.expansions == 10 and cost.length == 4.0


TRAP = "S#G\n.#.\n..."
"""The goal behind a wall: the straight line to it points into the wall."""


def test_greedy_on_the_euclidean_reward_is_trapped_where_the_wall_hides_the_goal():
    """Euclidean R on TRAP: from S, (1,0) and (2,0) (a tie broken upward) the greedy walk loops between S and
    (1,0); from (2,1), (2,2), (1,2) it reaches the goal on a shortest path: 3 of 6 states."""
    tables = build_env(parse_layout(TRAP, name="trap"), algorithm_config({"distance_reward": {"enabled": True}}))
    out = greedy_on_reward(tables)
    assert (out.from_start, out.optimal_states, out.states) == (False, 3, 6) and math.isnan(out.start_length)


def test_greedy_on_the_geodesic_reward_is_optimal_from_every_state():
    """Geodesic R on TRAP: the reward is minus the planner's cost-to-go, so its greedy walk is a shortest path."""
    algo = algorithm_config({"distance_reward": {"enabled": True, "metric": "geodesic"}})
    out = greedy_on_reward(build_env(parse_layout(TRAP, name="trap"), algo))
    assert (out.from_start, out.start_length, out.optimal_states, out.share) == (True, 6.0, 6, 1.0)


def test_greedy_on_eq_11s_reward_takes_the_first_move_that_does_not_collide():
    """Eq. 11 pays every move alike (-1, a collision -2, the goal 10): the walk takes the lowest-index free move,
    so S goes down and (1,0) back up (a loop), (2,0) up into it; (2,1) right, (2,2) and (1,2) up reach the goal."""
    out = greedy_on_reward(build_env(parse_layout(TRAP, name="trap"), algorithm_config()))
    assert (out.from_start, out.optimal_states, out.states) == (False, 3, 6)


def test_the_memoriser_preset_is_q_with_the_geodesic_reward_gamma_0_and_alpha_1():
    """memoriser_geo: geodesic R, gamma 0 in every state (Eq. 10 with C_gamma = k_gamma = 0), alpha 1."""
    cfg = compose_config(["algorithm=memoriser_geo"])
    a = cfg.algorithm
    assert a.alpha == 1.0 and a.distance_reward.enabled and a.distance_reward.metric == "geodesic"
    assert a.model.kind == "none" and not a.dyna2.enabled and a.epsilon.schedule == "inverse"
    tables = build_env(parse_layout(TRAP, name="trap"), a)
    assert not tables.gamma.any()


@pytest.mark.parametrize("seed", [0, 1])
def test_the_memoriser_learns_the_last_reward_of_each_pair_and_nothing_else(seed):
    """After training, every Q(s, a) the memoriser changed is exactly r(s, a): no credit is assigned."""
    from qpp.learn import train

    cfg = compose_config(["algorithm=memoriser_geo"])
    grid = parse_layout("S...\n.##.\n...G", name="small")
    result = train(cfg.algorithm, grid, seed, {"max_episodes": 20}, {"patience": 3})
    reward = build_env(grid, cfg.algorithm).reward
    touched = result.q_table != 0.0
    assert touched.any() and np.array_equal(result.q_table[touched], reward[touched])


def test_the_controls_command_prints_the_planner_the_field_and_the_greedy_walk(capsys):
    """python -m pipelines.maps controls env1: the planner's optimum 38 with its expansions (those of bfs), the field's
    states, and the memoriser's reward optimal from the start and from every state."""
    from pipelines.maps import main
    from qpp.maps import load_map

    assert main(["controls", "env1"]) == 0
    line = capsys.readouterr().out.strip()
    grid = load_map(compose_config(["map=env1"]).map)
    assert line.startswith("env1 (4 moves): the planner: optimum 38, 0 episodes, ")
    assert f"{bfs(grid).expanded} expansions" in line and f"{grid.n_free} states" in line
    assert "greedy on memoriser_geo's immediate reward: optimal from the start (38)" in line
    assert line.endswith(f"of {grid.n_free - 1} states (100.0%)")


def test_the_controls_command_refuses_an_unknown_preset_in_one_line(capsys):
    """A preset that does not exist: exit 2 and one error line."""
    from pipelines.maps import main

    assert main(["controls", "env1", "--algorithm", "nothing_such"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "nothing_such" in err[0]
