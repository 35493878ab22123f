"""Tests of qpp.maps: the Grid type, the map readers, their error messages, our maps and the CLI."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from qpp.maps import (
    ACTIONS4,
    ACTIONS8,
    PACKAGED_MAPS,
    Grid,
    MapError,
    actions_of,
    load_map,
    parse_layout,
    bfs,
    random_map,
    read_movingai_map,
    read_scen,
)

ROOT = Path(__file__).resolve().parents[1]
MAP_CONF = ROOT / "conf" / "map"
BENCHMARKS = ("empty-8-8", "maze-32-32-2", "room-32-32-4")
MAP_KEYS = {"name", "layout", "file", "start", "goal", "scen", "scen_index", "moves"}


def map_error(fn, *args, **kwargs) -> str:
    """Run fn, assert it raises a one-line MapError, and return the message."""
    with pytest.raises(MapError) as info:
        fn(*args, **kwargs)
    message = str(info.value)
    assert "\n" not in message, message
    return message


def write(tmp_path: Path, name: str, text: str | bytes) -> Path:
    """A file in tmp_path with the given content."""
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def movingai(rows: list[str], height: int | None = None, width: int | None = None) -> str:
    """The text of a Moving AI map with the given rows (header sizes default to the rows')."""
    height = len(rows) if height is None else height
    width = len(rows[0]) if width is None else width
    return f"type octile\nheight {height}\nwidth {width}\nmap\n" + "\n".join(rows) + "\n"


def conf(name: str):
    """A conf/map/*.yaml file as a DictConfig."""
    return OmegaConf.load(MAP_CONF / f"{name}.yaml")


SMALL = """
S..#
.#..
...G
"""

# ---------------------------------------------------------------------------------------------- Grid


def test_actions_are_up_right_down_left_then_diagonals():
    """Action indices follow docs/readings.md §1: up, right, down, left, and the 8-move set extends the 4-move set."""
    assert ACTIONS4 == ((-1, 0), (0, 1), (1, 0), (0, -1))
    assert ACTIONS8[:4] == ACTIONS4 and len(set(ACTIONS8)) == 8
    assert actions_of(4) is ACTIONS4 and actions_of(8) is ACTIONS8


def test_actions_of_rejects_other_move_counts():
    """moves other than 4 or 8 is a MapError."""
    assert "4 or 8" in map_error(actions_of, 6)


def test_grid_indexing_round_trips():
    """index(cell) is r * W + c and cell() inverts it."""
    g = parse_layout(SMALL, name="small")
    assert (g.H, g.W, g.n_cells, g.n_free) == (3, 4, 12, 10)
    assert g.index((2, 3)) == 11
    assert all(g.cell(g.index((r, c))) == (r, c) for r in range(3) for c in range(4))


def test_grid_blocked_is_read_only_copy():
    """The blocked array is a read-only copy: neither it nor the caller's array can change the grid."""
    arr = np.zeros((2, 3), dtype=bool)
    g = Grid("g", arr, (0, 0), (1, 2))
    arr[1, 1] = True
    assert not g.blocked[1, 1]
    with pytest.raises(ValueError):
        g.blocked[0, 1] = True


def test_step_stays_on_collisions():
    """Moving off the grid or into a blocked cell leaves the agent in place; free moves go there."""
    g = parse_layout(SMALL, name="small")
    assert g.step((0, 0), 0) == (0, 0)  # up: off the grid
    assert g.step((0, 0), 3) == (0, 0)  # left: off the grid
    assert g.step((0, 2), 1) == (0, 2)  # right: into '#'
    assert g.step((0, 0), 1) == (0, 1)
    assert g.step((0, 0), 2) == (1, 0)


def test_step_diagonal_needs_both_orthogonal_neighbours_free():
    """A diagonal move is refused when either orthogonal neighbour is blocked (no corner cutting)."""
    g = parse_layout(SMALL, name="small", moves=8)
    assert g.step((0, 0), 5) == (0, 0)  # down-right to (1,1) is blocked itself
    assert g.step((1, 0), 4) == (1, 0)  # up-right to (0,1): (1,1) is blocked
    assert g.step((0, 2), 5) == (0, 2)  # down-right to (1,3): (0,3) is blocked
    assert g.step((1, 2), 5) == (2, 3)  # down-right with (1,3) and (2,2) free
    assert g.step((2, 1), 7) == (2, 1)  # up-left to (1,0): (1,1) is blocked


def test_is_free_is_false_off_grid_and_on_blocked():
    """is_free is True only for on-grid free cells."""
    g = parse_layout(SMALL, name="small")
    assert g.is_free((0, 0)) and not g.is_free((0, 3)) and not g.is_free((-1, 0)) and not g.is_free((3, 0))


def test_with_start_goal_validates():
    """with_start_goal returns a new grid and refuses a blocked start."""
    g = parse_layout(SMALL, name="small")
    h = g.with_start_goal([2, 0], (0, 1))
    assert (h.start, h.goal, g.start) == ((2, 0), (0, 1), (0, 0))
    assert "(1, 1) is a blocked cell" in map_error(g.with_start_goal, (1, 1), (2, 3))


def test_to_layout_round_trips():
    """to_layout gives back the drawing parse_layout read."""
    g = parse_layout(SMALL, name="small")
    assert g.to_layout() == SMALL.lstrip("\n")


# ---------------------------------------------------------------------------------------------- layouts


def test_parse_layout_reads_cells_start_goal():
    """'#' is blocked, S and G are free start and goal, leading blank lines are skipped."""
    g = parse_layout(SMALL, name="small", moves=8)
    assert g.start == (0, 0) and g.goal == (2, 3) and g.moves == 8 and g.name == "small"
    assert g.blocked[0, 3] and g.blocked[1, 1] and g.blocked.sum() == 2


def test_an_ascii_layouts_start_and_goal_are_row_col_cells():
    """On an asymmetric 3 x 4 drawing, S in line 1 column 3 is cell (0, 2) and G in line 3 column 2 is (2, 1) (row,
    col, from 0; swapped they would be (2, 0) and (1, 2), both free); the env tables start and end at the states
    r * W + c, 2 and 9, and the goal is entered from its neighbours (1, 1), (2, 0) and (2, 2)."""
    from qpp.config import algorithm_config
    from qpp.env import build_env

    g = parse_layout("..S.\n....\n.G..", name="asymmetric")
    assert (g.H, g.W) == (3, 4)
    assert g.start == (0, 2) and g.goal == (2, 1)
    t = build_env(g, algorithm_config())
    assert (t.start, t.goal) == (2, 9)
    into_goal = {g.cell(int(s)) for s in np.flatnonzero((t.next_state == t.goal).any(axis=1)) if s != t.goal}
    assert into_goal == {(1, 1), (2, 0), (2, 2)}


def test_layout_ragged_rows_name_the_line():
    """A row of another width is reported at its line in the layout text."""
    msg = map_error(parse_layout, "S...\n..\n...G\n", name="x", source="lay")
    assert msg.startswith("lay:2:") and "2 characters" in msg


def test_layout_unknown_character_names_line_and_column():
    """An unknown character is reported with line and column (counted from 1, blank lines included)."""
    msg = map_error(parse_layout, "\nS..\n.x.\n..G\n", name="x", source="lay")
    assert msg.startswith("lay:3:2:") and "'x'" in msg


def test_layout_without_start():
    """A layout with no S is refused."""
    assert "no start" in map_error(parse_layout, "...\n..G\n", name="x", source="lay")


def test_layout_with_several_starts_names_the_second():
    """A second S is reported at its line and column."""
    msg = map_error(parse_layout, "S..\n.S.\n..G\n", name="x", source="lay")
    assert msg.startswith("lay:2:2:") and "several starts" in msg


def test_layout_without_goal():
    """A layout with no G is refused."""
    assert "no goal" in map_error(parse_layout, "S..\n...\n", name="x", source="lay")


def test_layout_with_several_goals_names_the_second():
    """A second G is reported at its line and column."""
    msg = map_error(parse_layout, "S.G\n..G\n", name="x", source="lay")
    assert msg.startswith("lay:2:3:") and "several goals" in msg


def test_layout_empty():
    """A layout of blank lines is refused."""
    assert "empty layout" in map_error(parse_layout, "\n  \n\n", name="x", source="lay")


def test_layout_unreachable_goal_names_the_goal_cell():
    """A goal walled off from the start is reported at the G's line and column."""
    msg = map_error(parse_layout, "S.#.\n..#G\n", name="x", source="lay")
    assert msg.startswith("lay:2:4:") and "unreachable" in msg


# ---------------------------------------------------------------------------------------------- .map files


def test_read_movingai_map_reads_terrain(tmp_path):
    """'.', 'G', 'S' are free; '@', 'O', 'T' and water 'W' are blocked; row 0 is the first map row."""
    path = write(tmp_path, "t.map", movingai([".GS@", "OTW."]))
    assert read_movingai_map(path).tolist() == [[False, False, False, True], [True, True, True, False]]


def test_read_packaged_maps_have_the_documented_sizes():
    """The packaged benchmark maps read with their header's size."""
    for name, size in (("empty-8-8", 8), ("maze-32-32-2", 32), ("room-32-32-4", 32)):
        assert read_movingai_map(PACKAGED_MAPS / f"{name}.map").shape == (size, size)
    assert not read_movingai_map(PACKAGED_MAPS / "empty-8-8.map").any()


def test_map_missing_header(tmp_path):
    """A file that starts with map rows is not a Moving AI map (line 1)."""
    path = write(tmp_path, "m.map", "....\n....\n")
    assert map_error(read_movingai_map, path).startswith(f"{path}:1:")


def test_map_garbled_header(tmp_path):
    """A header line with a non-numeric height is reported at its line."""
    path = write(tmp_path, "m.map", "type octile\nheight eight\nwidth 4\nmap\n....\n")
    msg = map_error(read_movingai_map, path)
    assert msg.startswith(f"{path}:2:") and "height" in msg


def test_map_header_cut_short(tmp_path):
    """A file ending inside the header names the missing line."""
    path = write(tmp_path, "m.map", "type octile\nheight 2\n")
    assert map_error(read_movingai_map, path).startswith(f"{path}:3:")


def test_map_height_disagrees_with_rows(tmp_path):
    """A header height other than the number of rows names the height line and the row lines."""
    path = write(tmp_path, "m.map", movingai(["....", "...."], height=3))
    msg = map_error(read_movingai_map, path)
    assert msg.startswith(f"{path}:2:") and "height 3" in msg and "2 map rows" in msg and "5..6" in msg


def test_map_width_disagrees_with_rows(tmp_path):
    """A header width other than every row's length names the width line."""
    path = write(tmp_path, "m.map", movingai(["....", "...."], width=5))
    msg = map_error(read_movingai_map, path)
    assert msg.startswith(f"{path}:3:") and "width 5" in msg and "4 characters" in msg


def test_map_ragged_rows(tmp_path):
    """A row shorter than the others is reported at its line."""
    path = write(tmp_path, "m.map", movingai(["....", "...", "...."], width=4))
    msg = map_error(read_movingai_map, path)
    assert msg.startswith(f"{path}:6:") and "3 characters" in msg


def test_map_unknown_character(tmp_path):
    """An unknown map character is reported with line and column."""
    path = write(tmp_path, "m.map", movingai(["....", "..x."]))
    msg = map_error(read_movingai_map, path)
    assert msg.startswith(f"{path}:6:3:") and "'x'" in msg


def test_map_empty_file(tmp_path):
    """An empty file is refused by name."""
    path = write(tmp_path, "m.map", "")
    assert map_error(read_movingai_map, path) == f"{path}: empty file"


def test_map_binary_with_nul_bytes(tmp_path):
    """A binary file (NUL bytes) is refused, not decoded."""
    path = write(tmp_path, "m.map", b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")
    assert "not a text file" in map_error(read_movingai_map, path)


def test_map_not_utf8(tmp_path):
    """Bytes that are not UTF-8 are refused with their offset."""
    header = b"type octile\nheight 1\nwidth 1\nmap\n"
    path = write(tmp_path, "m.map", header + b"\xff\n")
    msg = map_error(read_movingai_map, path)
    assert msg.startswith(str(path)) and f"byte {len(header)} is not UTF-8" in msg


# ---------------------------------------------------------------------------------------------- .scen files


def test_read_scen_converts_x_y_to_row_col():
    """A .scen line's (x, y) become (row, col) = (y, x); the header is not a scenario."""
    scen = read_scen(PACKAGED_MAPS / "empty-8-8-even-1.scen")
    assert len(scen) == 32
    second = scen[1]  # "0 empty-8-8.map 8 8 5 3 5 6 3.00000000"
    assert (second.start, second.goal, second.optimal_length) == ((3, 5), (6, 5), 3.0)
    assert (second.bucket, second.map, second.width, second.height, second.line) == (0, "empty-8-8.map", 8, 8, 3)


def test_read_scen_counts_documented_lines():
    """The packaged scenario files hold 32, 230 and 130 scenarios."""
    counts = [len(read_scen(PACKAGED_MAPS / f"{m}-even-1.scen")) for m in BENCHMARKS]
    assert counts == [32, 230, 130]


def test_scen_bad_header(tmp_path):
    """A scenario file without 'version' is refused at line 1."""
    path = write(tmp_path, "s.scen", "0\tm.map\t8\t8\t0\t0\t1\t0\t1\n")
    assert map_error(read_scen, path).startswith(f"{path}:1:")


def test_scen_wrong_field_count(tmp_path):
    """A line with missing fields is reported at its line."""
    path = write(tmp_path, "s.scen", "version 1\n0\tm.map\t8\t8\t0\t0\t1\t0\t1\n0\tm.map\t8\t8\t0\n")
    msg = map_error(read_scen, path)
    assert msg.startswith(f"{path}:3:") and "got 5" in msg


def test_scen_non_numeric_field(tmp_path):
    """A non-integer coordinate is reported at its line."""
    path = write(tmp_path, "s.scen", "version 1\n0\tm.map\t8\t8\tzero\t0\t1\t0\t1\n")
    assert map_error(read_scen, path).startswith(f"{path}:2:")


def test_scen_point_outside_its_map(tmp_path):
    """A start outside the line's own width and height is reported at its line."""
    path = write(tmp_path, "s.scen", "version 1\n0\tm.map\t8\t8\t8\t0\t1\t0\t1\n")
    msg = map_error(read_scen, path)
    assert msg.startswith(f"{path}:2:") and "outside" in msg


# ---------------------------------------------------------------------------------------------- load_map


def test_load_map_takes_start_goal_and_length_from_scen():
    """With file and scen, start, goal and optimal length come from line scen_index."""
    g = load_map({"file": "maze-32-32-2.map", "scen": "maze-32-32-2-even-1.scen", "scen_index": 1})
    assert (g.name, g.start, g.goal, g.moves) == ("maze-32-32-2-scen1", (23, 23), (19, 10), 4)
    assert g.optimal_length == pytest.approx(33.24264069, abs=1e-8)  # the planner's, equal to the line's


def test_load_map_explicit_start_goal_from_file_path(tmp_path):
    """A file given by path with explicit [r, c] start and goal loads, named by its stem and the pair."""
    path = write(tmp_path, "mine.map", movingai(["...", ".@.", "..."]))
    g = load_map({"file": str(path), "start": [0, 0], "goal": [2, 2], "moves": 8})
    assert (g.name, g.start, g.goal, g.moves, g.optimal_length) == ("mine-s0.0-g2.2", (0, 0), (2, 2), 8, None)
    assert g.meta["family"] == "mine" and load_map({"file": str(path), "start": [0, 0], "goal": [2, 1]}).name == (
        "mine-s0.0-g2.1")


def test_load_map_file_not_found():
    """A map file found neither as given nor among the packaged maps is named in the error."""
    msg = map_error(load_map, {"file": "nowhere/missing.map", "start": [0, 0], "goal": [1, 1]})
    assert msg.startswith("nowhere/missing.map:") and "not found" in msg


def test_load_map_scen_not_found():
    """A missing scenario file is named in the error."""
    msg = map_error(load_map, {"file": "empty-8-8.map", "scen": "missing.scen"})
    assert msg.startswith("missing.scen:") and "not found" in msg


def test_load_map_scen_index_out_of_range():
    """A scenario index past the end names the file and the valid range."""
    msg = map_error(load_map, {"file": "maze-32-32-2.map", "scen": "maze-32-32-2-even-1.scen", "scen_index": 500})
    assert msg == f"{PACKAGED_MAPS / 'maze-32-32-2-even-1.scen'}: scenario index 500 out of range 0..229"


def test_load_map_scen_for_another_map_size():
    """A scenario written for another map size names the scenario line and both sizes."""
    msg = map_error(load_map, {"file": "empty-8-8.map", "scen": "maze-32-32-2-even-1.scen", "scen_index": 0})
    assert msg.startswith(f"{PACKAGED_MAPS / 'maze-32-32-2-even-1.scen'}:2:") and "32 x 32" in msg and "8 x 8" in msg


def test_load_map_scen_start_blocked(tmp_path):
    """A scenario whose start is blocked on the map names the scenario line."""
    mp = write(tmp_path, "m.map", movingai(["@...", "...."]))
    sc = write(tmp_path, "m.scen", "version 1\n0\tm.map\t4\t2\t0\t0\t3\t1\t4\n")
    msg = map_error(load_map, {"file": str(mp), "scen": str(sc)})
    assert msg.startswith(f"{sc}:2:") and "blocked" in msg


def test_load_map_start_off_grid():
    """A start outside the map names the map file and the grid size."""
    msg = map_error(load_map, {"file": "empty-8-8.map", "start": [8, 0], "goal": [1, 1]})
    assert msg.startswith(str(PACKAGED_MAPS / "empty-8-8.map")) and "off the 8 x 8 grid" in msg


def test_load_map_goal_blocked():
    """A goal on a blocked cell is refused."""
    msg = map_error(load_map, {"file": "maze-32-32-2.map", "start": [1, 1], "goal": [0, 0]})
    assert "goal (0, 0) is a blocked cell" in msg


def test_load_map_start_equals_goal():
    """Start and goal on the same cell is refused."""
    assert "same cell" in map_error(load_map, {"file": "empty-8-8.map", "start": [2, 2], "goal": [2, 2]})


def test_load_map_goal_unreachable(tmp_path):
    """A goal walled off from the start is refused, naming the file."""
    path = write(tmp_path, "m.map", movingai(["..@.", "..@.", "..@."]))
    msg = map_error(load_map, {"file": str(path), "start": [0, 0], "goal": [2, 3], "moves": 8})
    assert msg.startswith(str(path)) and "unreachable" in msg and "8 moves" in msg


def test_load_map_both_layout_and_file():
    """Giving both a layout and a file is refused."""
    msg = map_error(load_map, {"name": "x", "layout": SMALL, "file": "empty-8-8.map"})
    assert msg.startswith("map config 'x':") and "layout and file" in msg


def test_load_map_neither_layout_nor_file():
    """Giving no map source at all is refused."""
    assert "got none" in map_error(load_map, {"name": "x"})


def test_load_map_only_start_without_goal():
    """A start without a goal is refused instead of half-using the scenario."""
    assert "both map.start and map.goal" in map_error(load_map, {"file": "empty-8-8.map", "start": [0, 0]})


def test_load_map_layout_error_names_config_and_line():
    """A mistake in a config layout is reported against the config name and the layout line."""
    msg = map_error(load_map, {"name": "mine", "layout": "S.\n.?\n.G\n"})
    assert msg.startswith("map config 'mine' layout:2:2:")


def test_load_map_missing_mandatory_value():
    """A '???' file (conf/map/movingai.yaml not completed) is a MapError naming the key."""
    assert "map.file must be given" in map_error(load_map, conf("movingai"))


def test_load_map_bad_moves():
    """moves other than 4 or 8 is refused."""
    assert "4 or 8" in map_error(load_map, {"layout": SMALL, "moves": 5})


def test_load_map_random_key_builds_random_map():
    """A config with a random section builds the seeded random map."""
    g = load_map({"random": {"size": 12, "density": 0.1, "seed": 4}, "moves": 8})
    ref = random_map(12, 0.1, 4, moves=8)
    assert g.name == "random-12-0.1-4" and g.moves == 8 and np.array_equal(g.blocked, ref.blocked)


# ---------------------------------------------------------------------------------------------- conf/map


@pytest.mark.parametrize("name", ["env1", "env2", *BENCHMARKS, "movingai", "random"])
def test_map_config_has_all_keys(name):
    """Every map config declares the common keys (null where unused)."""
    assert MAP_KEYS <= set(conf(name).keys())


@pytest.mark.parametrize("name", ["env1", "env2", *BENCHMARKS, "random"])
def test_map_config_loads(name):
    """Every complete map config loads into a grid with 4 moves."""
    g = load_map(conf(name))
    assert g.moves == 4 and bfs(g) is not None


def test_benchmark_config_switches_to_8_moves():
    """map.moves=8 on a benchmark config keeps the scenario and its octile length."""
    cfg = conf("room-32-32-4")
    cfg.moves = 8
    g = load_map(cfg)
    assert g.moves == 8 and g.optimal_length == pytest.approx(22.24264069)  # scen line 3


# ---------------------------------------------------------------------------------------------- env1, env2


@pytest.fixture(scope="module")
def envs():
    return load_map(conf("env1")), load_map(conf("env2"))


def test_env_maps_are_20_by_20(envs):
    """env1 and env2 are 20 x 20 (docs/readings.md §7)."""
    assert all((g.H, g.W) == (20, 20) for g in envs)


def test_env_maps_are_about_20_percent_blocked(envs):
    """env1 and env2 have 18 to 22 % blocked cells (docs/readings.md §7: about 20 %)."""
    assert all(0.18 <= g.blocked.mean() <= 0.22 for g in envs)


def test_env_maps_start_and_goal_in_opposite_corners(envs):
    """Both maps start in the top-left corner and end in the bottom-right one."""
    assert all(g.start == (0, 0) and g.goal == (19, 19) for g in envs)


def test_env2_is_at_least_90_percent_identical_to_env1(envs):
    """env2 differs from env1 in a handful of cells (>= 90 % identical) but is not a copy."""
    diff = int((envs[0].blocked != envs[1].blocked).sum())
    assert 0 < diff <= 40


def test_env_optimal_paths_differ(envs):
    """env2's optimal path is another cell sequence, of another length, than env1's."""
    p1, p2 = bfs(envs[0]), bfs(envs[1])
    assert p1.path != p2.path and p1.steps != p2.steps


def test_env1_optimal_path_is_blocked_in_env2(envs):
    """env1's optimal path crosses a cell that env2 blocks, so transfer must relearn (docs/readings.md §6, Table 4)."""
    assert any(envs[1].blocked[cell] for cell in bfs(envs[0]).path)


def test_env_maps_solvable_with_4_moves(envs):
    """Both maps have a 4-move path from start to goal (38 and 40 steps)."""
    assert [bfs(g).steps for g in envs] == [38, 40]


def test_env1_has_costlier_alternative_routes(envs):
    """Heading for env1's right-hand gap first costs at least 12 steps more than the optimum."""
    g = envs[0]
    via = (3, 15)  # just above the gap (4, 15)
    detour = bfs(g.with_start_goal(g.start, via)).steps + bfs(g.with_start_goal(via, g.goal)).steps
    assert detour >= bfs(g).steps + 12


# ---------------------------------------------------------------------------------------------- random_map


def test_random_map_is_solvable_with_corner_start_goal():
    """Random maps keep start (0,0) and goal (n-1,n-1) free and reachable."""
    for seed in range(5):
        g = random_map(16, 0.3, seed)
        assert (g.start, g.goal) == ((0, 0), (15, 15)) and bfs(g) is not None


def test_random_map_density_matches_request():
    """The blocked fraction is the requested density, to one cell."""
    g = random_map(32, 0.25, 7)
    assert abs(g.blocked.sum() - 0.25 * 32 * 32) <= 1


def test_random_map_is_deterministic_per_seed():
    """The same seed gives the same map; another seed another map."""
    a, b, c = random_map(16, 0.2, 3), random_map(16, 0.2, 3), random_map(16, 0.2, 4)
    assert np.array_equal(a.blocked, b.blocked) and not np.array_equal(a.blocked, c.blocked)
    assert a.name == "random-16-0.2-3"


def test_random_map_rejects_bad_density():
    """A density outside [0, 1) is a MapError."""
    assert "density" in map_error(random_map, 8, 1.5, 0)


# ---------------------------------------------------------------------------------------------- CLI


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pipelines.maps", *args], capture_output=True, text=True, timeout=60, cwd=ROOT
    )


def test_cli_check_benchmarks_match_their_scenarios():
    """`check` on each packaged Moving AI map with its scenario file exits 0 and reports size, free cells and that
    the planner reproduces every scenario's optimal length (the benchmark's own ground truth)."""
    for name, size, free, lines in (("empty-8-8", 8, 64, 32), ("maze-32-32-2", 32, 666, 230),
                                    ("room-32-32-4", 32, 682, 130)):
        folder = ROOT / "qpp" / "data" / "maps"
        proc = run_cli("check", str(folder / f"{name}.map"), "--scen", str(folder / f"{name}-even-1.scen"))
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert f"{size} x {size}" in proc.stdout and f"{free} free" in proc.stdout
        assert f"{lines} scenarios, {lines} match" in proc.stdout


def test_cli_check_finds_packaged_maps_by_bare_name():
    """`check` looks bare names up among the packaged maps; without --scen it only reports the size."""
    proc = run_cli("check", "room-32-32-4.map")
    assert proc.returncode == 0 and "32 x 32" in proc.stdout and "682 free" in proc.stdout


def test_cli_check_missing_file_exits_2(tmp_path):
    """`check` on a file that does not exist exits 2 with a one-line error naming it."""
    proc = run_cli("check", str(tmp_path / "none.map"))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "none.map" in proc.stderr


def test_cli_check_bad_file_exits_2_with_one_line(tmp_path):
    """`check` on a garbled map exits 2 with a one-line error naming the file and no traceback."""
    path = write(tmp_path, "bad.map", "type octile\nheight 2\nwidth 2\nmap\n..\n.x\n")
    proc = run_cli("check", str(path))
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and f"{path}:6:2:" in proc.stderr and "Traceback" not in proc.stderr


def test_cli_check_wrong_scenario_length_exits_1(tmp_path):
    """`check` with a scenario whose optimal length is wrong exits 1 and prints the mismatching line."""
    good = (PACKAGED_MAPS / "empty-8-8-even-1.scen").read_text().splitlines()
    good[3] = good[3].replace("6.24264069", "6.50000000")
    scen = write(tmp_path, "bad.scen", "\n".join(good) + "\n")
    proc = run_cli("check", str(PACKAGED_MAPS / "empty-8-8.map"), "--scen", str(scen))
    assert proc.returncode == 1
    assert "1 mismatch" in proc.stdout and f"{scen}:4:" in proc.stdout


def test_scenario_sample_is_a_fixed_permutation_and_selects_its_line():
    """map.scen_sample=k takes line scenario_sample(n)[k]: a fixed seeded permutation, same on every call."""
    from qpp.maps import scenario_sample

    order = scenario_sample(230)
    assert sorted(order) == list(range(230)) and order == scenario_sample(230) and order != list(range(230))
    base = {"file": "maze-32-32-2.map", "scen": "maze-32-32-2-even-1.scen", "moves": 8}
    by_sample = load_map({**base, "scen_sample": 3})
    by_index = load_map({**base, "scen_index": order[3]})
    assert (by_sample.start, by_sample.goal, by_sample.optimal_length) == (by_index.start, by_index.goal,
                                                                           by_index.optimal_length)
    msg = map_error(load_map, {**base, "scen_sample": 230})
    assert "maze-32-32-2-even-1.scen" in msg and "out of range" in msg


# --------------------------------------------------------------------------------------------------
# content, not paths and one convention for positions


def test_digest_follows_the_contents_not_the_path(tmp_path):
    """Two copies of a map in different folders have one digest; one changed cell, another start, goal, move
    set or diagonal cost give another."""
    text = (PACKAGED_MAPS / "empty-8-8.map").read_text()
    (tmp_path / "elsewhere").mkdir()
    a, b = write(tmp_path, "a.map", text), write(tmp_path / "elsewhere", "b.map", text)
    ga = load_map({"file": str(a), "start": [0, 0], "goal": [7, 7]})
    gb = load_map({"file": str(b), "start": [0, 0], "goal": [7, 7]})
    assert ga.digest() == gb.digest()
    edited = write(tmp_path, "c.map", text.replace("........\n", "...@....\n", 1))
    gc = load_map({"file": str(edited), "start": [0, 0], "goal": [7, 7]})
    assert int(gc.blocked.sum()) == int(ga.blocked.sum()) + 1 and gc.digest() != ga.digest()
    others = {ga.with_start_goal((0, 1), (7, 7)).digest(), ga.with_start_goal((0, 0), (7, 6)).digest(),
              dataclasses.replace(ga, moves=8).digest(), dataclasses.replace(ga, diagonal_cost="sqrt2").digest(),
              ga.digest()}
    assert len(others) == 5


def test_packaged_name_wins_over_a_local_file_and_says_so(tmp_path, monkeypatch, caplog):
    """A bare packaged name means the packaged map, and a same-named file in the working folder is warned
    about; ./NAME uses the local file."""
    import logging

    from qpp.maps import movingai as reader

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(reader, "_WARNED", set())
    write(tmp_path, "maze-32-32-2.map", (PACKAGED_MAPS / "empty-8-8.map").read_text())
    with caplog.at_level(logging.WARNING, logger="qpp.maps"):
        packaged = load_map({"file": "maze-32-32-2.map", "start": [1, 1], "goal": [1, 2]})
    assert packaged.blocked.shape == (32, 32)
    assert "using the packaged map file" in caplog.text and "./maze-32-32-2.map" in caplog.text
    local = load_map({"file": "./maze-32-32-2.map", "start": [1, 1], "goal": [1, 2]})
    assert local.blocked.shape == (8, 8)


def test_scen_length_is_recomputed_and_a_wrong_line_warned(tmp_path, monkeypatch, caplog):
    """A .scen line with a wrong optimal length: warned (file:line), and the planner's length is kept; a right
    line is quiet. Hand-worked: on the empty 8 x 8 map (0,0) -> (7,7) is 7 diagonals = 7 sqrt 2."""
    import logging
    import math

    from qpp.maps import movingai as reader

    monkeypatch.setattr(reader, "_WARNED", set())
    write(tmp_path, "e.map", (PACKAGED_MAPS / "empty-8-8.map").read_text())
    good, bad = 7 * math.sqrt(2), 3.0
    write(tmp_path, "e.scen", f"version 1\n0\te.map\t8\t8\t0\t0\t7\t7\t{good:.8f}\n0\te.map\t8\t8\t0\t0\t7\t7\t{bad}\n")
    with caplog.at_level(logging.WARNING, logger="qpp.maps"):
        g0 = load_map({"file": str(tmp_path / "e.map"), "scen": str(tmp_path / "e.scen"), "scen_index": 0})
        assert caplog.text == ""
        g1 = load_map({"file": str(tmp_path / "e.map"), "scen": str(tmp_path / "e.scen"), "scen_index": 1})
    assert g0.optimal_length == g1.optimal_length == pytest.approx(good, abs=1e-12)
    assert f"{tmp_path / 'e.scen'}:3:" in caplog.text and "disagrees" in caplog.text
    assert g0.digest() != g1.digest()  # the scenario line is part of what the run key holds
    assert g0.name == "e-scen0" and g1.name == "e-scen1"


def test_check_by_packaged_name():
    """`python -m pipelines.maps check maze-32-32-2` finds the packaged map by its name."""
    proc = subprocess.run([sys.executable, "-m", "pipelines.maps", "check", "maze-32-32-2"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(str(PACKAGED_MAPS / "maze-32-32-2.map")) and "32 x 32" in proc.stdout


@pytest.mark.parametrize("layout, fragment", [
    ("S.#\n.#G\n", "goal (1, 2) is unreachable from start (0, 0) with 4 moves ((row, col) counted from 0)"),
    ("S.S\n..G\n", "several starts 'S' (at line:column 1:1, 1:3)"),
])
def test_positions_in_one_convention(layout, fragment):
    """File positions are LINE:COL from 1 in the prefix; cells are (row, col) and say they count from 0."""
    msg = map_error(parse_layout, layout, name="t", source="lay")
    assert fragment in msg, msg
    assert msg.split(": ", 1)[0] in ("lay:2:3", "lay:1:3")
