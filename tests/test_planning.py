"""Tests of the reference planners (qpp.maps.search): BFS and octile A* against the Moving AI scenarios and by hand."""

from __future__ import annotations

import heapq
import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qpp.maps import (
    ACTIONS4,
    ACTIONS8,
    PACKAGED_MAPS,
    SQRT2,
    Grid,
    MapError,
    parse_layout,
    Route,
    astar_octile,
    bfs,
    path_length,
    random_map,
    read_movingai_map,
    read_scen,
    shortest_path,
    successor_table,
)

BENCHMARKS = ("empty-8-8", "maze-32-32-2", "room-32-32-4")


def benchmark_grid(name: str, moves: int) -> tuple[Grid, list]:
    """A packaged benchmark map (start and goal from its first scenario) and all its scenarios."""
    scenarios = read_scen(PACKAGED_MAPS / f"{name}-even-1.scen")
    blocked = read_movingai_map(PACKAGED_MAPS / f"{name}.map")
    return Grid(name, blocked, scenarios[0].start, scenarios[0].goal, moves=moves), scenarios


def dijkstra_octile(blocked: np.ndarray, start, goal, deltas=ACTIONS8) -> float:
    """Plain Dijkstra over the move rule (no corner cutting), written independently of the planners."""
    h, w = blocked.shape
    dist = {start: 0.0}
    heap = [(0.0, start)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if (r, c) == goal:
            return d
        if d > dist[(r, c)]:
            continue
        for dr, dc in deltas:
            nr, nc = r + dr, c + dc
            if not (0 <= nr < h and 0 <= nc < w) or blocked[nr, nc]:
                continue
            if dr and dc and (blocked[r + dr, c] or blocked[r, c + dc]):
                continue
            nd = d + (SQRT2 if dr and dc else 1.0)
            if nd < dist.get((nr, nc), math.inf):
                dist[(nr, nc)] = nd
                heapq.heappush(heap, (nd, (nr, nc)))
    return math.inf


def assert_valid_plan(grid: Grid, plan: Route, moves: int) -> None:
    """The plan starts and ends right, and each step is a legal move of the given move set."""
    assert plan.path[0] == grid.start and plan.path[-1] == grid.goal
    assert plan.steps == len(plan.path) - 1
    g = grid if grid.moves == moves else Grid(grid.name, grid.blocked, grid.start, grid.goal, moves=moves)
    for here, there in zip(plan.path, plan.path[1:]):
        assert there in {g.step(here, a) for a in range(moves)} and there != here


# ---------------------------------------------------------------------------------------------- benchmarks


@pytest.mark.parametrize("name", BENCHMARKS)
def test_astar_reproduces_every_scenario_length(name):
    """Octile A* finds each scenario's optimal length (|diff| < 1e-4) on every line of the shared files."""
    grid, scenarios = benchmark_grid(name, moves=8)
    wrong = []
    for sc in scenarios:
        plan = astar_octile(grid.with_start_goal(sc.start, sc.goal))
        if plan is None or not abs(plan.length - sc.optimal_length) < 1e-4:
            wrong.append((sc.line, sc.optimal_length, None if plan is None else plan.length))
    assert not wrong, wrong[:5]


def test_bfs_on_empty_map_is_manhattan_distance():
    """On the empty 8 x 8 map, BFS length equals the Manhattan distance for every scenario pair."""
    grid, scenarios = benchmark_grid("empty-8-8", moves=4)
    for sc in scenarios:
        plan = bfs(grid.with_start_goal(sc.start, sc.goal))
        manhattan = abs(sc.start[0] - sc.goal[0]) + abs(sc.start[1] - sc.goal[1])
        assert plan.steps == manhattan and plan.length == manhattan


def test_bfs_is_a_lower_bound_respecting_4_move_path_on_benchmarks():
    """On the maze, 4-move BFS paths are legal and never shorter than the octile optimum."""
    grid, scenarios = benchmark_grid("maze-32-32-2", moves=4)
    for sc in scenarios[:40]:
        g = grid.with_start_goal(sc.start, sc.goal)
        plan = bfs(g)
        assert_valid_plan(g, plan, moves=4)
        assert plan.steps >= sc.optimal_length - 1e-9


# ---------------------------------------------------------------------------------------------- by hand


CORRIDOR = """
#######
#S...G#
#######
"""


def test_bfs_corridor():
    """In a 1-wide corridor the only path walks straight along it: 4 steps."""
    plan = bfs(parse_layout(CORRIDOR, name="corridor"))
    assert plan.path == ((1, 1), (1, 2), (1, 3), (1, 4), (1, 5))
    assert (plan.steps, plan.length) == (4, 4.0)


def test_astar_corridor_has_no_diagonal_shortcut():
    """With 8 moves the corridor still needs 4 straight steps."""
    plan = astar_octile(parse_layout(CORRIDOR, name="corridor", moves=8))
    assert (plan.steps, plan.length) == (4, 4.0)


def test_astar_takes_a_free_diagonal():
    """On an open 2 x 2 grid, A* goes diagonally: one step of length sqrt 2."""
    plan = astar_octile(parse_layout("S.\n.G", name="open", moves=8))
    assert plan.path == ((0, 0), (1, 1)) and plan.length == pytest.approx(SQRT2)


def test_astar_refuses_to_cut_a_corner():
    """With one orthogonal neighbour blocked, the diagonal is forbidden: two straight steps instead."""
    plan = astar_octile(parse_layout("S#\n.G", name="corner", moves=8))
    assert plan.path == ((0, 0), (1, 0), (1, 1)) and plan.length == 2.0


def test_astar_pillar_forbids_the_three_diagonal_routes():
    """Hand-worked: the pillar at (2,2) forbids every 3-diagonal route, so the optimum is 2 diagonals + 3 straight."""
    layout = """
S....
.....
..#..
....G
"""
    plan = astar_octile(parse_layout(layout, name="room", moves=8))
    # Without the pillar: 3 diagonals + 1 straight (1 + 3 sqrt 2). Every row 1 -> 2 diagonal either
    # enters (2,2) or has it as an orthogonal neighbour, except (1,0)->(2,1) and (1,3)->(2,4), which
    # leave no legal way on (to (3,2) past the pillar; off the grid).
    assert plan.length == pytest.approx(3 + 2 * SQRT2) and plan.steps == 5
    open_room = parse_layout(layout.replace("#", "."), name="open", moves=8)
    assert astar_octile(open_room).length == pytest.approx(1 + 3 * SQRT2)


def test_bfs_uses_only_the_4_moves_on_an_8_move_grid():
    """bfs is the 4-connected reference whatever the grid's moves: across an open 3 x 3 grid it takes 4 straight
    steps, where the 8 moves would take 2 diagonals."""
    plan = bfs(parse_layout("S..\n...\n..G", name="open", moves=8))
    assert (plan.steps, plan.length) == (4, 4.0)


def test_astar_prices_a_diagonal_at_sqrt2_where_routes_compete():
    """Hand-made: over the top is 8 diagonals + 3 straight (3 + 8 sqrt 2 = 14.31), along the bottom 1 diagonal +
    13 straight (13 + sqrt 2 = 14.41). A* takes the top, as an independent Dijkstra does; a diagonal priced 1.5
    would cost them 15 and 14.5 and take the bottom (7 diagonals against 10 straight steps: 7 sqrt 2 < 10 < 10.5)."""
    layout = """
..............
....#.........
.S.#..........
..#...........
....#.........
..#...........
............G.
"""
    grid = parse_layout(layout, name="two_routes", moves=8)
    plan = astar_octile(grid)
    diagonals = sum(1 for (r0, c0), (r1, c1) in zip(plan.path, plan.path[1:]) if r0 != r1 and c0 != c1)
    assert (diagonals, plan.steps - diagonals) == (8, 3)
    assert plan.length == pytest.approx(3 + 8 * SQRT2)
    assert plan.length == pytest.approx(dijkstra_octile(grid.blocked, grid.start, grid.goal))
    assert_valid_plan(grid, plan, 8)


def test_bfs_around_a_wall():
    """BFS goes around a wall: a U-turn of 8 steps, not the blocked 2-step line."""
    layout = """
S#G
.#.
.#.
...
"""
    plan = bfs(parse_layout(layout, name="u"))
    assert plan.steps == 8 and plan.path[4] == (3, 1)


def test_shortest_path_dispatches_on_moves():
    """shortest_path is BFS for 4 moves and octile A* for 8 moves."""
    layout = "S..\n...\n..G"
    assert shortest_path(parse_layout(layout, name="a")).length == 4.0
    assert shortest_path(parse_layout(layout, name="a", moves=8)).length == pytest.approx(2 * SQRT2)


def test_planners_return_none_without_a_path():
    """A grid whose goal is unreachable cannot be built; a planner on a hand-made one returns None."""
    with pytest.raises(MapError):
        parse_layout("S#G", name="x")
    grid = parse_layout("S.G", name="x")
    blocked = np.array([[False, True, False]])
    object.__setattr__(grid, "blocked", blocked)  # bypass validation on purpose: the cells and their move rule
    object.__setattr__(grid, "successors", successor_table(blocked, grid.actions))
    assert bfs(grid) is None and astar_octile(grid) is None


# ---------------------------------------------------------------------------------------------- path_length


def test_path_length_counts_straight_and_diagonal_steps():
    """path_length gives 1 per straight and sqrt 2 per diagonal step."""
    assert path_length([(0, 0), (0, 1), (1, 2), (2, 2)]) == 2 + SQRT2
    assert path_length([(3, 3)]) == 0.0


def test_path_length_counts_a_stay_as_zero():
    """A repeated cell (collision) adds nothing."""
    assert path_length([(0, 0), (0, 0), (0, 1)]) == 1.0


def test_path_length_rejects_jumps():
    """Cells that are not neighbours are a ValueError."""
    with pytest.raises(ValueError):
        path_length([(0, 0), (0, 2)])


# ---------------------------------------------------------------------------------------------- properties


@st.composite
def small_grids(draw, moves: int):
    """Random solvable grids up to 9 x 9 with random start and goal."""
    h, w = draw(st.integers(2, 9)), draw(st.integers(2, 9))
    cells = draw(st.lists(st.booleans(), min_size=h * w, max_size=h * w))
    blocked = np.array(cells).reshape(h, w)
    free = [tuple(map(int, x)) for x in np.argwhere(~blocked)]
    if len(free) < 2:
        blocked[0, 0] = blocked[h - 1, w - 1] = False
        free = [(0, 0), (h - 1, w - 1)]
    start = draw(st.sampled_from(free))
    goal = draw(st.sampled_from([c for c in free if c != start]))
    try:
        return Grid("prop", blocked, start, goal, moves=moves)
    except MapError:
        blocked[:, :] = False  # unreachable: clear the map, keep the pair
        return Grid("prop", blocked, start, goal, moves=moves)


@settings(max_examples=60, deadline=None)
@given(small_grids(moves=8))
def test_astar_matches_independent_dijkstra(grid):
    """A* length equals an independent octile Dijkstra's, and its path is legal, on random grids."""
    plan = astar_octile(grid)
    assert plan.length == pytest.approx(dijkstra_octile(grid.blocked, grid.start, grid.goal), abs=1e-9)
    assert_valid_plan(grid, plan, moves=8)


@settings(max_examples=60, deadline=None)
@given(small_grids(moves=4))
def test_bfs_matches_independent_dijkstra(grid):
    """BFS steps equal an independent 4-move Dijkstra's, and its path is legal, on random grids."""
    plan = bfs(grid)
    assert_valid_plan(grid, plan, moves=4)
    assert plan.steps == dijkstra_octile(grid.blocked, grid.start, grid.goal, ACTIONS4) == plan.length


def test_planners_are_deterministic():
    """Planning twice on the same grid returns the same path."""
    grid = random_map(24, 0.25, 1, moves=8)
    assert astar_octile(grid).path == astar_octile(grid).path
    assert bfs(grid).path == bfs(grid).path


def test_planners_are_fast_on_128_by_128():
    """BFS and A* on a 128 x 128 random map each take well under a second."""
    grid = random_map(128, 0.25, 0, moves=8)
    for planner in (bfs, astar_octile):
        t0 = time.perf_counter()
        assert planner(grid) is not None
        assert time.perf_counter() - t0 < 1.0
