"""The environment tables (docs/readings.md §1) and the gymnasium adapter."""

from __future__ import annotations

from gymnasium.utils.env_checker import check_env

from qpp.config import algorithm_config
from qpp.env import build_env, make_gym_env
from qpp.maps import parse_layout

GRID = parse_layout("S.#\n...\n#.G", name="t")


def test_tables_collisions_stay_and_goal_rewards():
    """Moves into obstacles or off the grid stay in place with -2; normal moves -1; entering the goal +10."""
    t = build_env(GRID, algorithm_config())
    up, right, down, left = range(4)
    s = GRID.index((0, 0))
    assert t.next_state[s, up] == s and t.collide[s, up] and t.reward[s, up] == -2
    assert t.next_state[s, right] == GRID.index((0, 1)) and t.reward[s, right] == -1
    assert t.next_state[GRID.index((0, 1)), right] == GRID.index((0, 1))  # into '#'
    assert t.reward[GRID.index((1, 2)), down] == 10 and t.reward[GRID.index((2, 1)), right] == 10
    assert t.goal == GRID.index((2, 2)) and t.start == 0


def test_eight_moves_forbid_corner_cutting():
    """With 8 moves a diagonal needs both orthogonal neighbours free, else it is a collision."""
    grid = parse_layout("S.#\n...\n#.G", name="t", moves=8)
    t = build_env(grid, algorithm_config())
    assert t.n_actions == 8
    down_right, up_right = 5, 4
    assert t.next_state[grid.index((0, 0)), down_right] == grid.index((1, 1))
    assert t.collide[grid.index((1, 1)), up_right]  # (0, 2) blocked target
    assert t.collide[grid.index((1, 0)), down_right]  # (2, 0) blocked: the corner may not be cut
    assert t.next_state[grid.index((1, 0)), down_right] == grid.index((1, 0))


def test_gym_adapter_passes_checker_and_separates_truncation():
    """The gymnasium adapter passes check_env; truncation at max_steps is not termination."""
    env = make_gym_env(GRID, max_steps=3)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert obs == 0
    for _ in range(2):
        _, r, terminated, truncated, info = env.step(0)
        assert r == -2 and not terminated and not truncated and info["collided"]
    _, _, terminated, truncated, _ = env.step(0)
    assert truncated and not terminated
    env.reset()
    for a in (1, 2, 2, 1):
        _, r, terminated, truncated, _ = env.step(a)
    assert terminated and not truncated and r == 10
