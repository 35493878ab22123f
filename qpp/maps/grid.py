"""The `Grid` type (docs/readings.md §1 and 7), its moves and the one move rule, and the one breadth-first search over it.

Coordinates are ``(row, col)`` with row 0 at the top, counted from 0 (messages say so: `CELLS`); a state is the
cell index ``r * W + c``. The move rule of docs/readings.md §1 exists once, as `successor_table`: every search, the
environment's tables and `Grid.step` read a grid's `Grid.successors`. `breadth_first` is the one BFS (the
reachability check of every map, the 4-move and fewest-moves planners, the connected components of a
generated map).

A `Grid` is always a solvable problem: start and goal are on the grid, free, distinct, and the goal is
reachable from the start. `Grid.digest` identifies the problem by its contents (the run key holds it,
`qpp.maps.content_keyed`), never by the file it came from. Every user mistake raises `MapError`, whose message
is one line ``SOURCE[:LINE[:COL]]: what is wrong`` (lines and columns counted from 1, `where`), so that it can
be printed as is.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from qpp.errors import QppError

ACTIONS4 = ((-1, 0), (0, 1), (1, 0), (0, -1))
"""(row, col) deltas of the 4 moves: up, right, down, left (action indices 0..3)."""
ACTIONS8 = ACTIONS4 + ((-1, 1), (1, 1), (1, -1), (-1, -1))
"""ACTIONS4 then the diagonals: up-right, down-right, down-left, up-left (indices 4..7)."""


class MapError(QppError, ValueError):
    """A user's mistake in a map: message is ONE line 'SOURCE[:LINE[:COL]]: what is wrong'."""


CELLS = "(row, col) counted from 0"
"""How every message names a cell; file positions are always LINE:COL counted from 1 (`where`)."""


def where(source: object, line: int | None = None, col: int | None = None) -> str:
    """'SOURCE[:LINE[:COL]]', the prefix of every MapError message (line and column counted from 1)."""
    text = str(source)
    if line is not None:
        text += f":{line}"
        if col is not None:
            text += f":{col}"
    return text


DIAGONAL_COSTS = ("1", "sqrt2")
"""Values of ``map.diagonal_cost``."""


def actions_of(moves: int) -> tuple[tuple[int, int], ...]:
    """The (row, col) deltas of the 4- or 8-move action set."""
    if isinstance(moves, bool) or moves not in (4, 8):
        raise MapError(f"map.moves: must be 4 or 8, got {moves!r}")
    return ACTIONS4 if moves == 4 else ACTIONS8


def successor_table(blocked: np.ndarray, actions: Sequence[tuple[int, int]]) -> np.ndarray:
    """The move rule of docs/readings.md §1: the successor state of every state (blocked ones included) under each action.

    int64 (H * W, len(actions)), states ``r * W + c``. Off the grid or into a blocked cell: stay. A diagonal
    needs both orthogonal neighbours free (no corner cutting, as in the Moving AI benchmark), else stay.
    """
    blocked = np.asarray(blocked, dtype=bool)
    h, w = blocked.shape
    rows, cols = np.indices((h, w))
    here = rows * w + cols
    table = np.empty((h * w, len(actions)), dtype=np.int64)
    for a, (dr, dc) in enumerate(actions):
        nr, nc = rows + dr, cols + dc
        inside = (0 <= nr) & (nr < h) & (0 <= nc) & (nc < w)
        nr, nc = np.clip(nr, 0, h - 1), np.clip(nc, 0, w - 1)
        ok = inside & ~blocked[nr, nc]
        if dr and dc:
            ok &= ~blocked[nr, cols] & ~blocked[rows, nc]
        table[:, a] = np.where(ok, nr * w + nc, here).ravel()
    return table


def breadth_first(successors: np.ndarray | list[list[int]], start: int, goal: int | None = None
                  ) -> dict[int, int | None]:
    """The one breadth-first search: the parent of every state reached from `start` over the moves of
    `successors` (a `successor_table`, or its ``tolist()`` for many searches on one table), expanded in action
    order (so the same table always gives the same parents); `start`'s parent is None. Stops when `goal` (if
    given) is taken from the queue."""
    table = successors.tolist() if isinstance(successors, np.ndarray) else successors
    parent: dict[int, int | None] = {start: None}
    queue = deque([start])
    while queue:
        s = queue.popleft()
        if s == goal:
            break
        for nxt in table[s]:
            if nxt not in parent:
                parent[nxt] = s
                queue.append(nxt)
    return parent


def reachable(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> bool:
    """Whether goal can be reached from start by orthogonal moves.

    Without corner cutting every diagonal step has a free orthogonal detour, so reachability is the
    same for 4 and 8 moves.
    """
    w = blocked.shape[1]
    goal_state = goal[0] * w + goal[1]
    return goal_state in breadth_first(successor_table(blocked, ACTIONS4), start[0] * w + start[1], goal_state)


def as_cell(value: object, what: str, source: str) -> tuple[int, int]:
    """A [row, col] pair of integers as a tuple, or a MapError naming `what`."""
    try:
        if isinstance(value, (str, bytes)):
            raise TypeError
        items = list(value)  # type: ignore[call-overload]  # also OmegaConf's ListConfig
    except TypeError:
        raise MapError(f"{source}: {what} must be [row, col], got {value!r}") from None
    ok = len(items) == 2 and all(
        isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) for v in items
    )
    if not ok:
        raise MapError(f"{source}: {what} must be [row, col] with two integers, got {items!r}")
    return (int(items[0]), int(items[1]))


def check_problem(
    blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int], source: str, *, moves: int
) -> None:
    """MapError unless start and goal are on the grid, free, distinct and joined by a path."""
    h, w = blocked.shape
    for what, (r, c) in (("start", start), ("goal", goal)):
        if not (0 <= r < h and 0 <= c < w):
            raise MapError(
                f"{source}: {what} ({r}, {c}) is off the {h} x {w} grid (rows 0..{h - 1}, cols 0..{w - 1}; {CELLS})"
            )
        if blocked[r, c]:
            raise MapError(f"{source}: {what} ({r}, {c}) is a blocked cell ({CELLS})")
    if start == goal:
        raise MapError(f"{source}: start and goal are the same cell {start} ({CELLS})")
    if not reachable(blocked, start, goal):
        raise MapError(f"{source}: goal {goal} is unreachable from start {start} with {moves} moves ({CELLS})")


@dataclass(frozen=True, eq=False)
class Grid:
    """A deterministic grid path-planning problem (docs/readings.md §1); always valid and solvable.

    Compared by identity (`eq=False`): two loads of the same map are different objects.
    """

    name: str
    """Name shown in logs and reports (config name, file stem, or random-SIZE-DENSITY-SEED)."""
    blocked: np.ndarray
    """(H, W) bool, True = blocked; a read-only copy of what was given."""
    start: tuple[int, int]
    """(row, col) of the start, row 0 at the top."""
    goal: tuple[int, int]
    """(row, col) of the goal; reaching it ends an episode."""
    moves: int = 4
    """4 (up, right, down, left) or 8 (plus diagonals, no corner cutting)."""
    source: str = "<config>"
    """Where the map came from (file path or config name), used in error messages."""
    optimal_length: float | None = None
    """The octile optimal length of a .scen line's start and goal, as the planner computes it (a line
    whose own value disagrees is warned about, see `load_map`)."""
    meta: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    """What the map's maker knows beyond the cells (perturbed cells, a generated map's family and pair
    bucket, the scenario line's own length): logged as ``map.<key>`` params by pipelines.train."""
    diagonal_cost: str = "1"
    """8 moves: "1" (a diagonal is one move: Eq. 11's reward, fewest-moves scoring) or "sqrt2" (reward and
    scoring by octile length); see ``MapConfig.diagonal_cost``."""
    successors: np.ndarray = dataclasses.field(init=False, repr=False)
    """int64 (H * W, moves), read-only: `successor_table` of this grid's moves (the move rule, computed once)."""

    def __post_init__(self) -> None:
        source = str(self.source)
        if self.diagonal_cost not in DIAGONAL_COSTS:
            raise MapError(f"{source}: map.diagonal_cost must be one of {', '.join(DIAGONAL_COSTS)}, "
                           f"got {self.diagonal_cost!r}")
        blocked = np.array(self.blocked, dtype=bool, copy=True)
        if blocked.ndim != 2 or blocked.size == 0:
            raise MapError(f"{source}: blocked must be a non-empty 2-D array, got shape {blocked.shape}")
        blocked.flags.writeable = False
        object.__setattr__(self, "blocked", blocked)
        object.__setattr__(self, "start", as_cell(self.start, "start", source))
        object.__setattr__(self, "goal", as_cell(self.goal, "goal", source))
        actions = actions_of(self.moves)
        object.__setattr__(self, "moves", int(self.moves))
        check_problem(blocked, self.start, self.goal, source, moves=self.moves)
        successors = successor_table(blocked, actions)
        successors.flags.writeable = False
        object.__setattr__(self, "successors", successors)

    def __repr__(self) -> str:
        return (
            f"Grid(name={self.name!r}, {self.H}x{self.W}, start={self.start}, goal={self.goal}, "
            f"moves={self.moves}, blocked={int(self.blocked.sum())})"
        )

    @property
    def H(self) -> int:  # noqa: N802 (the paper's name)
        """Number of rows."""
        return int(self.blocked.shape[0])

    @property
    def W(self) -> int:  # noqa: N802
        """Number of columns."""
        return int(self.blocked.shape[1])

    @property
    def n_cells(self) -> int:
        """H * W: the number of states, blocked ones included (state index = r * W + c)."""
        return self.H * self.W

    @property
    def n_free(self) -> int:
        """Number of free cells."""
        return int(self.n_cells - self.blocked.sum())

    @property
    def actions(self) -> tuple[tuple[int, int], ...]:
        """The (row, col) deltas of this grid's actions (ACTIONS4 or ACTIONS8)."""
        return actions_of(self.moves)

    @property
    def n_actions(self) -> int:
        """Number of actions (= moves)."""
        return self.moves

    def successors_of(self, moves: int) -> np.ndarray:
        """`successor_table` of the 4- or 8-move set on this grid's cells (ACTIONS8 begins with ACTIONS4)."""
        if moves <= self.moves:
            return self.successors[:, : len(actions_of(moves))]
        return successor_table(self.blocked, actions_of(moves))

    def index(self, cell: tuple[int, int]) -> int:
        """State index of a cell: r * W + c."""
        return cell[0] * self.W + cell[1]

    def cell(self, i: int) -> tuple[int, int]:
        """Cell (r, c) of a state index."""
        r, c = divmod(int(i), self.W)
        return (r, c)

    def is_free(self, cell: tuple[int, int]) -> bool:
        """True if the cell is on the grid and not blocked."""
        r, c = cell
        return 0 <= r < self.H and 0 <= c < self.W and not self.blocked[r, c]

    def step(self, cell: tuple[int, int], a: int) -> tuple[int, int]:
        """Successor of action index `a` from `cell`; stays in place on a collision (docs/readings.md §1)."""
        return self.cell(self.successors[self.index(cell), a])

    def with_start_goal(self, start: Sequence[int], goal: Sequence[int]) -> Grid:
        """The same map with another start and goal (validated; optimal_length and meta cleared)."""
        return dataclasses.replace(self, start=start, goal=goal, optimal_length=None, meta={})

    def digest(self) -> str:
        """sha256 (hex) of what defines the problem: the cells, start, goal, moves, diagonal cost and a
        scenario line's own length; never where the map was read from. The run key holds it."""
        h = hashlib.sha256()
        h.update(f"{self.H}x{self.W};{self.start};{self.goal};{self.moves};{self.diagonal_cost};".encode())
        h.update(f"{self.meta.get('scen.optimal_length')};{self.optimal_length};".encode())
        h.update(np.packbits(self.blocked, axis=None).tobytes())
        return h.hexdigest()

    def to_layout(self) -> str:
        """The map as an ASCII layout that `parse_layout` reads back."""
        rows = [["#" if b else "." for b in row] for row in self.blocked.tolist()]
        rows[self.start[0]][self.start[1]] = "S"
        rows[self.goal[0]][self.goal[1]] = "G"
        return "\n".join("".join(row) for row in rows) + "\n"
