"""The grid world as tables (docs/readings.md §1), built once per map, and a gymnasium adapter.

States are cell indices ``r * W + c`` (blocked cells included, never visited). For every state and action
the tables hold the successor, whether the move collided (the agent stays in place), and the reward, so
that the learning kernels never call Python per step. The episode terminates on reaching the goal;
truncation at ``max_steps`` is not termination, and no update treats it as terminal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qpp.config import algorithm_config
from qpp.maps import Grid, actions_of
from qpp.planning import distance_field


@dataclass(frozen=True, eq=False)
class EnvTables:
    """Transition and reward tables of one grid, ready for the kernels."""

    grid: Grid
    next_state: np.ndarray
    """int64 (S, A): successor state of each state and action."""
    collide: np.ndarray
    """bool (S, A): the move hit an obstacle or the border (the agent stayed)."""
    reward: np.ndarray
    """float64 (S, A): reward of each state and action."""
    gamma: np.ndarray
    """float64 (S,): discount applied when bootstrapping from each successor state."""
    dist_goal: np.ndarray
    """float64 (S,): Euclidean distance of each cell centre to the goal (whatever `distance_reward.metric` is)."""
    free: np.ndarray
    """bool (S,): the cell is free."""
    start: int
    goal: int

    @property
    def n_states(self) -> int:
        return self.next_state.shape[0]

    @property
    def n_actions(self) -> int:
        return self.next_state.shape[1]


def transition_tables(grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """Successor and collision flag of every (state, action): the map's deterministic dynamics (the move rule,
    `Grid.successors`, as a writable copy; a collision leaves the agent in place)."""
    next_state = np.array(grid.successors, dtype=np.int64)
    collide = next_state == np.arange(grid.n_cells)[:, None]
    return next_state, collide


def distances_to(grid: Grid, cell: tuple[int, int]) -> np.ndarray:
    """Euclidean distance of every cell centre to `cell`, flattened to states."""
    rows, cols = np.indices((grid.H, grid.W))
    return np.hypot(rows - cell[0], cols - cell[1]).ravel().astype(np.float64)


def move_lengths(grid: Grid) -> np.ndarray:
    """Length of each action's move in the grid's reward metric: 1, or sqrt 2 for a diagonal with
    ``map.diagonal_cost: sqrt2`` on an 8-move grid (docs/readings.md §8)."""
    lengths = np.ones(len(actions_of(grid.moves)), dtype=np.float64)
    if grid.moves == 8 and grid.diagonal_cost == "sqrt2":
        lengths[[a for a, (dr, dc) in enumerate(actions_of(8)) if dr and dc]] = np.sqrt(2.0)
    return lengths


METRICS = ("euclidean", "geodesic")
"""The distance d(s, target) of Eq. 3-10: straight line (the paper) or shortest path on the map."""


def distances_by(grid: Grid, cell: tuple[int, int], metric: str = "euclidean") -> np.ndarray:
    """d(s, `cell`) for every state by `metric`: 'euclidean' (`distances_to`) or 'geodesic' (`distance_field`).

    Geodesic: the planner's shortest-path distance with the map's moves and costs (a diagonal costs sqrt 2 with
    ``map.diagonal_cost: sqrt2``, else 1: fewest moves). Cells from which
    `cell` cannot be reached (blocked cells, other components) get 1 + the largest finite distance, so that they
    are farther than every reachable cell and every table built from d stays finite. The agent never enters
    them: the start reaches the goal, so they lie outside its component.
    """
    if metric == "euclidean":
        return distances_to(grid, cell)
    if metric != "geodesic":
        raise ValueError(f"unknown distance metric {metric!r}: must be one of {', '.join(METRICS)}")
    d = distance_field(grid, cell, diagonal_cost=float(move_lengths(grid).max()))
    far = ~np.isfinite(d)
    d[far] = 1.0 + float(d[~far].max())
    return d


def build_env(grid: Grid, algo) -> EnvTables:
    """Tables for `grid` under the algorithm config's rewards, discount and switch R.

    Paper rewards (Eq. 11): `rewards.move` for a normal move, `rewards.collide` for a collision,
    `rewards.goal` on reaching the goal. On an 8-move grid with ``map.diagonal_cost: sqrt2`` (docs/readings.md §8) a
    normal move earns `rewards.move` times its length (sqrt 2 for a diagonal); collisions are unchanged.
    With switch R (paper 5.2, Eq. 9-10, docs/readings.md §4 R), a move that does not reach the goal into s_new earns
    -k_d d(s_new, goal) (whatever its length), plus (collide - move) more on a collision, and bootstrapping
    from s_new is discounted by C_gamma - k_gamma d(s_new, goal), clipped to [0, 1] unless
    ``distance_reward.gamma_clip`` is false (then negative beyond C_gamma / k_gamma, as printed). d is
    `distance_reward.metric`: the straight line (the paper) or the geodesic distance.
    `distance_reward.form: shaping` replaces Eq. 9-10 by potential-based shaping of Eq. 11's rewards,
    r' = r + gamma Phi(s') - Phi(s), Phi = -k_phi d(s, goal), with the constant gamma: Phi(goal) = 0, so the
    optimal policy is that of the unshaped task (Ng, Harada and Russell 1999).

    Switch R lives here rather than among the pieces of ``qpp.learn``: it changes no step of learning but the task
    itself, the reward of every (s, a) and the discount of every state that every kernel (real steps, chains,
    Dyna-2, the baselines' planning) and value iteration (``qpp.mdp``) read from these tables, built once per map.
    """
    next_state, collide = transition_tables(grid)
    dist_goal = distances_to(grid, grid.goal)
    goal = grid.index(grid.goal)
    rw = algo.rewards
    dr = algo.distance_reward
    paper_r = dr.enabled and dr.form == "paper"
    if paper_r:
        d = distances_by(grid, grid.goal, dr.metric)
        reward = -dr.k_d * d[next_state] + np.where(collide, rw.collide - rw.move, 0.0)
        gamma = dr.C_gamma - dr.k_gamma * d
        if dr.gamma_clip:
            gamma = np.clip(gamma, 0.0, 1.0)
    else:
        reward = np.where(collide, rw.collide, rw.move * move_lengths(grid)).astype(np.float64)
        gamma = np.full(grid.n_cells, float(algo.gamma))
    reward = np.where(next_state == goal, rw.goal, reward).astype(np.float64)
    # A state cannot move into the goal by colliding, so only true arrivals earn the goal reward;
    # the goal itself is terminal and never acted from.
    if dr.enabled and not paper_r:  # form: shaping
        phi = -dr.k_phi * distances_by(grid, grid.goal, dr.metric)
        reward = reward + float(algo.gamma) * phi[next_state] - phi[:, None]
    return EnvTables(
        grid=grid,
        next_state=next_state,
        collide=collide,
        reward=np.ascontiguousarray(reward),
        gamma=np.ascontiguousarray(gamma, dtype=np.float64),
        dist_goal=dist_goal,
        free=~np.asarray(grid.blocked).ravel(),
        start=grid.index(grid.start),
        goal=goal,
    )


def make_gym_env(grid: Grid, algo=None, max_steps: int | None = None):
    """A gymnasium.Env over the same tables (observation: state index; action: move index)."""
    import gymnasium as gym
    from gymnasium import spaces

    tables = build_env(grid, algo if algo is not None else algorithm_config())
    limit = int(max_steps) if max_steps is not None else 10 * grid.n_free

    class GridPathEnv(gym.Env):
        """Deterministic grid path planning: reward per docs/readings.md §1, terminated at the goal, truncated at max_steps."""

        metadata = {"render_modes": []}

        def __init__(self) -> None:
            self.observation_space = spaces.Discrete(tables.n_states)
            self.action_space = spaces.Discrete(tables.n_actions)
            self.tables = tables
            self._state = tables.start
            self._t = 0

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self._state = tables.start
            self._t = 0
            return int(self._state), {}

        def step(self, action):
            a = int(action)
            s = self._state
            s2 = int(tables.next_state[s, a])
            r = float(tables.reward[s, a])
            self._state = s2
            self._t += 1
            terminated = s2 == tables.goal
            truncated = (not terminated) and self._t >= limit
            return s2, r, terminated, truncated, {"collided": bool(tables.collide[s, a])}

    return GridPathEnv()
