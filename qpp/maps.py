"""Grid maps (SPEC 1 and 7): one `Grid` type, its readers and their validation.

Three ways to get a map, all returning a validated `Grid`:

* `parse_layout`: an ASCII drawing (``.`` free, ``#`` blocked, ``S`` start, ``G`` goal), as used by
  our own maps env1 and env2 in ``conf/map/``;
* `read_movingai_map` + `read_scen`: the Moving AI benchmark formats (Sturtevant 2012), with packaged
  copies in ``qpp/data/maps/``;
* `random_map`: seeded random obstacles for the scaling study;
* `qpp.mapgen.generate` (generated mazes, rooms and random maps with bucketed start-goal pairs) and
  `qpp.mapgen.perturb` (seeded changes of cells of another map).

`load_map` picks one of them from a ``map`` config. Every user mistake raises `MapError`, whose
message is one line ``SOURCE[:LINE[:COL]]: what is wrong`` (lines and columns counted from 1), so
that it can be printed as is.

Coordinates are ``(row, col)`` with row 0 at the top, counted from 0 (messages say so: `CELLS`). A
`Grid` is always a solvable problem: start and goal are on the grid, free, distinct, and the goal is
reachable from the start. `Grid.digest` identifies the problem by its contents (the run key holds it,
`content_keyed`), never by the file it came from.

Command line: ``python -m qpp.maps check FILE.map|NAME [--scen FILE.scen] [--moves 4|8]`` (NAME: a packaged map).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import logging
import math
import sys
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from qpp.errors import QppError

__all__ = [
    "ACTIONS4",
    "ACTIONS8",
    "PACKAGED_MAPS",
    "Grid",
    "MapError",
    "Scenario",
    "actions_of",
    "content_keyed",
    "load_map",
    "main",
    "parse_layout",
    "random_map",
    "read_movingai_map",
    "read_scen",
]

log = logging.getLogger("qpp.maps")

PACKAGED_MAPS = Path(__file__).resolve().parent / "data" / "maps"
"""Folder of the packaged Moving AI maps and scenarios; `load_map` looks up bare names here."""

ACTIONS4 = ((-1, 0), (0, 1), (1, 0), (0, -1))
"""(row, col) deltas of the 4 moves: up, right, down, left (action indices 0..3)."""
ACTIONS8 = ACTIONS4 + ((-1, 1), (1, 1), (1, -1), (-1, -1))
"""ACTIONS4 then the diagonals: up-right, down-right, down-left, up-left (indices 4..7)."""


class MapError(QppError, ValueError):
    """A user's mistake in a map: message is ONE line 'SOURCE[:LINE[:COL]]: what is wrong'."""


CELLS = "(row, col) counted from 0"
"""How every message names a cell; file positions are always LINE:COL counted from 1 (`_where`)."""


def _where(source: object, line: int | None = None, col: int | None = None) -> str:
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


def _successor(blocked: np.ndarray, cell: tuple[int, int], delta: tuple[int, int]) -> tuple[int, int]:
    """The deterministic move rule of SPEC 1 (shared by `Grid.step` and the planners).

    Off the grid or into a blocked cell: stay. A diagonal needs both orthogonal neighbours free
    (no corner cutting, as in the Moving AI benchmark), else stay.
    """
    r, c = cell
    dr, dc = delta
    nr, nc = r + dr, c + dc
    h, w = blocked.shape
    if not (0 <= nr < h and 0 <= nc < w) or blocked[nr, nc]:
        return cell
    if dr and dc and (blocked[nr, c] or blocked[r, nc]):
        return cell
    return (nr, nc)


def _reachable(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> bool:
    """Whether goal can be reached from start by orthogonal moves.

    Without corner cutting every diagonal step has a free orthogonal detour, so reachability is the
    same for 4 and 8 moves.
    """
    free = (~blocked).tolist()
    h, w = blocked.shape
    seen = [[False] * w for _ in range(h)]
    seen[start[0]][start[1]] = True
    queue = deque([start])
    while queue:
        r, c = queue.popleft()
        if (r, c) == goal:
            return True
        for dr, dc in ACTIONS4:
            nr, nc = r + dr, c + dc
            if 0 <= nr < h and 0 <= nc < w and free[nr][nc] and not seen[nr][nc]:
                seen[nr][nc] = True
                queue.append((nr, nc))
    return False


def _as_cell(value: object, what: str, where: str) -> tuple[int, int]:
    """A [row, col] pair of integers as a tuple, or a MapError naming `what`."""
    try:
        if isinstance(value, (str, bytes)):
            raise TypeError
        items = list(value)  # type: ignore[call-overload]  # also OmegaConf's ListConfig
    except TypeError:
        raise MapError(f"{where}: {what} must be [row, col], got {value!r}") from None
    ok = len(items) == 2 and all(
        isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) for v in items
    )
    if not ok:
        raise MapError(f"{where}: {what} must be [row, col] with two integers, got {items!r}")
    return (int(items[0]), int(items[1]))


def _check_problem(
    blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int], where: str, *, moves: int
) -> None:
    """MapError unless start and goal are on the grid, free, distinct and joined by a path."""
    h, w = blocked.shape
    for what, (r, c) in (("start", start), ("goal", goal)):
        if not (0 <= r < h and 0 <= c < w):
            raise MapError(
                f"{where}: {what} ({r}, {c}) is off the {h} x {w} grid (rows 0..{h - 1}, cols 0..{w - 1}; {CELLS})"
            )
        if blocked[r, c]:
            raise MapError(f"{where}: {what} ({r}, {c}) is a blocked cell ({CELLS})")
    if start == goal:
        raise MapError(f"{where}: start and goal are the same cell {start} ({CELLS})")
    if not _reachable(blocked, start, goal):
        raise MapError(f"{where}: goal {goal} is unreachable from start {start} with {moves} moves ({CELLS})")


@dataclass(frozen=True, eq=False)
class Grid:
    """A deterministic grid path-planning problem (SPEC 1); always valid and solvable.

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

    def __post_init__(self) -> None:
        where = str(self.source)
        if self.diagonal_cost not in DIAGONAL_COSTS:
            raise MapError(f"{where}: map.diagonal_cost must be one of {', '.join(DIAGONAL_COSTS)}, "
                           f"got {self.diagonal_cost!r}")
        blocked = np.array(self.blocked, dtype=bool, copy=True)
        if blocked.ndim != 2 or blocked.size == 0:
            raise MapError(f"{where}: blocked must be a non-empty 2-D array, got shape {blocked.shape}")
        blocked.flags.writeable = False
        object.__setattr__(self, "blocked", blocked)
        object.__setattr__(self, "start", _as_cell(self.start, "start", where))
        object.__setattr__(self, "goal", _as_cell(self.goal, "goal", where))
        actions_of(self.moves)
        object.__setattr__(self, "moves", int(self.moves))
        _check_problem(blocked, self.start, self.goal, where, moves=self.moves)

    def __repr__(self) -> str:
        return (
            f"Grid(name={self.name!r}, {self.H}x{self.W}, start={self.start}, goal={self.goal}, "
            f"moves={self.moves}, blocked={int(self.blocked.sum())})"
        )

    @property
    def H(self) -> int:  # noqa: N802 (the paper's and SPEC's name)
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
        """Successor of action index `a` from `cell`; stays in place on a collision (SPEC 1)."""
        return _successor(self.blocked, cell, self.actions[a])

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


# --------------------------------------------------------------------------------------------------
# ASCII layouts

LAYOUT_CHARS = {".": False, "#": True, "S": False, "G": False}
"""Layout characters and whether each is blocked."""


def parse_layout(text: str, *, name: str, source: str = "<config>", moves: int = 4) -> Grid:
    """A Grid from an ASCII drawing: '.' free, '#' blocked, 'S' start, 'G' goal.

    Leading and trailing blank lines and trailing whitespace are ignored; line numbers in errors
    count the lines of `text` as given, from 1.
    """
    lines = str(text).split("\n")
    numbered = [(i + 1, line.rstrip()) for i, line in enumerate(lines)]
    while numbered and not numbered[0][1]:
        numbered.pop(0)
    while numbered and not numbered[-1][1]:
        numbered.pop()
    if not numbered:
        raise MapError(f"{source}: empty layout (draw the map with . # S G)")
    width = len(numbered[0][1])
    starts: list[tuple[int, int, int, int]] = []  # (row, col, line, column)
    goals: list[tuple[int, int, int, int]] = []
    blocked = np.zeros((len(numbered), width), dtype=bool)
    for r, (ln, line) in enumerate(numbered):
        if len(line) != width:
            raise MapError(
                f"{_where(source, ln)}: row has {len(line)} characters, the first row "
                f"(line {numbered[0][0]}) has {width}"
            )
        for c, ch in enumerate(line):
            if ch not in LAYOUT_CHARS:
                raise MapError(
                    f"{_where(source, ln, c + 1)}: unknown character {ch!r} (use . free, # blocked, S start, G goal)"
                )
            blocked[r, c] = LAYOUT_CHARS[ch]
            if ch == "S":
                starts.append((r, c, ln, c + 1))
            elif ch == "G":
                goals.append((r, c, ln, c + 1))
    for what, ch, found in (("start", "S", starts), ("goal", "G", goals)):
        if not found:
            raise MapError(f"{source}: no {what} '{ch}' in the layout")
        if len(found) > 1:
            places = ", ".join(f"{ln}:{col}" for _, _, ln, col in found)
            raise MapError(
                f"{_where(source, found[1][2], found[1][3])}: several {what}s '{ch}' (at line:column {places})")
    start, goal = starts[0][:2], goals[0][:2]
    if not _reachable(blocked, start, goal):
        ln, col = goals[0][2:]
        raise MapError(f"{_where(source, ln, col)}: goal {goal} is unreachable from start {start} with {moves} moves "
                       f"({CELLS})")
    return Grid(name=name, blocked=blocked, start=start, goal=goal, moves=moves, source=source)


# --------------------------------------------------------------------------------------------------
# Moving AI formats (https://movingai.com/benchmarks/formats.html)

MOVINGAI_CHARS = {".": False, "G": False, "S": False, "@": True, "O": True, "T": True, "W": True}
"""Moving AI terrain and whether we treat it as blocked.

'.' and 'G' are ground, 'S' is swamp (passable); '@' and 'O' are out of bounds, 'T' trees.
'W' (water, enterable only from water) is treated as blocked: our agent walks on ground only.
"""


def _read_text(path: Path) -> str:
    """The text of a map or scenario file, or a MapError for missing, empty or binary files."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise MapError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise MapError(f"{path}: is a directory, not a file") from None
    except OSError as e:
        raise MapError(f"{path}: cannot read ({e.strerror})") from None
    if not data.strip():
        raise MapError(f"{path}: empty file")
    nul = data.find(b"\x00")
    if nul >= 0:
        raise MapError(f"{path}: not a text file (NUL byte at offset {nul})")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise MapError(f"{path}: not a text file (byte {e.start} is not UTF-8)") from None
    return text


def _header_int(path: Path, ln: int, line: str, key: str) -> int:
    parts = line.split()
    if len(parts) != 2 or parts[0] != key or not (parts[1].isascii() and parts[1].isdigit()) or int(parts[1]) == 0:
        raise MapError(f"{_where(path, ln)}: expected '{key} N' with N a positive integer, got {line!r}")
    return int(parts[1])


def read_movingai_map(path: str | Path) -> np.ndarray:
    """The (H, W) blocked array of a Moving AI .map file (see MOVINGAI_CHARS; water is blocked).

    Header: 'type octile', 'height H', 'width W', 'map', then H rows of W characters.
    """
    path = Path(path)
    lines = _read_text(path).split("\n")
    lines = [line.rstrip("\r") for line in lines]
    while lines and not lines[-1].strip():
        lines.pop()

    def header(i: int) -> str:
        if i >= len(lines):
            raise MapError(f"{_where(path, i + 1)}: file ends inside the header (expected 'type octile', "
                           "'height H', 'width W', 'map')")
        return lines[i].strip()

    first = header(0)
    if first.split()[:1] != ["type"]:
        raise MapError(f"{_where(path, 1)}: not a Moving AI map: expected 'type octile', got {first[:40]!r}")
    if first.split() != ["type", "octile"]:
        raise MapError(f"{_where(path, 1)}: unsupported map type {first!r} (only 'type octile')")
    height = _header_int(path, 2, header(1), "height")
    width = _header_int(path, 3, header(2), "width")
    if header(3) != "map":
        raise MapError(f"{_where(path, 4)}: expected 'map', got {header(3)[:40]!r}")
    rows = lines[4:]
    if not rows:
        raise MapError(f"{_where(path, 4)}: no map rows after 'map' (header says height {height})")
    if len(rows) != height:
        first_row, last_row = 5, 4 + len(rows)
        raise MapError(
            f"{_where(path, 2)}: header says height {height}, but the file has {len(rows)} map rows "
            f"(lines {first_row}..{last_row})"
        )
    lengths = {len(row) for row in rows}
    if len(lengths) == 1 and width not in lengths:
        raise MapError(
            f"{_where(path, 3)}: header says width {width}, but every map row has {lengths.pop()} characters"
        )
    blocked = np.zeros((height, width), dtype=bool)
    for r, row in enumerate(rows):
        ln = r + 5
        if len(row) != width:
            raise MapError(f"{_where(path, ln)}: row has {len(row)} characters, expected width {width}")
        for c, ch in enumerate(row):
            if ch not in MOVINGAI_CHARS:
                raise MapError(f"{_where(path, ln, c + 1)}: unknown map character {ch!r} (known: . G S @ O T W)")
            blocked[r, c] = MOVINGAI_CHARS[ch]
    return blocked


@dataclass(frozen=True)
class Scenario:
    """One line of a Moving AI .scen file, converted to (row, col)."""

    bucket: int
    """Difficulty bucket (the benchmark's grouping by optimal length)."""
    map: str
    """Map file named by the line (e.g. 'maze-32-32-2.map')."""
    width: int
    """Width of that map."""
    height: int
    """Height of that map."""
    start: tuple[int, int]
    """(row, col) = (start_y, start_x) of the file."""
    goal: tuple[int, int]
    """(row, col) = (goal_y, goal_x) of the file."""
    optimal_length: float
    """Octile optimal length (straight 1, diagonal sqrt 2, no corner cutting)."""
    line: int = dataclasses.field(default=0, compare=False)
    """Line number in the file (1 = the 'version' header), for error messages."""


def read_scen(path: str | Path) -> list[Scenario]:
    """The scenarios of a Moving AI .scen file ('version 1' header, then tab-separated lines)."""
    path = Path(path)
    lines = _read_text(path).split("\n")
    head = lines[0].strip().split()
    if len(head) != 2 or head[0] != "version":
        raise MapError(f"{_where(path, 1)}: not a Moving AI scenario file: expected 'version 1', got {lines[0][:40]!r}")
    try:
        float(head[1])
    except ValueError:
        raise MapError(f"{_where(path, 1)}: bad version {head[1]!r}") from None
    out: list[Scenario] = []
    names = "bucket map width height start_x start_y goal_x goal_y optimal_length"
    for i, raw in enumerate(lines[1:]):
        ln = i + 2
        line = raw.rstrip("\r")
        if not line.strip():
            continue
        fields = line.split("\t") if "\t" in line else line.split()
        if len(fields) != 9:
            raise MapError(f"{_where(path, ln)}: expected 9 tab-separated fields ({names}), got {len(fields)}")
        try:
            bucket, width, height, sx, sy, gx, gy = (int(fields[k]) for k in (0, 2, 3, 4, 5, 6, 7))
        except ValueError:
            raise MapError(f"{_where(path, ln)}: bucket, width, height and coordinates must be integers") from None
        try:
            length = float(fields[8])
        except ValueError:
            raise MapError(f"{_where(path, ln)}: optimal_length {fields[8]!r} is not a number") from None
        if not math.isfinite(length) or length < 0:
            raise MapError(f"{_where(path, ln)}: optimal_length {fields[8]!r} must be finite and >= 0")
        if width <= 0 or height <= 0:
            raise MapError(f"{_where(path, ln)}: map size {width} x {height} must be positive")
        for what, x, y in (("start", sx, sy), ("goal", gx, gy)):
            if not (0 <= x < width and 0 <= y < height):
                raise MapError(
                    f"{_where(path, ln)}: {what} x={x} y={y} is outside the line's own {width} x {height} map"
                )
        out.append(Scenario(bucket, fields[1], width, height, (sy, sx), (gy, gx), length, line=ln))
    if not out:
        raise MapError(f"{path}: no scenario lines after the 'version' header")
    return out


def _resolve(path: str | Path, what: str) -> Path:
    """The file a map config or the CLI names (issue 13: a local file never shadows a packaged one silently).

    A bare name (no folder part) of a packaged file is the packaged file: a file of that name in the working
    folder is warned about, once, and used only when written as a path (``./NAME``). Any other path is used as
    given (relative to the current directory); a path that does not exist falls back to its bare name among
    the packaged files. A bare name without suffix also finds the packaged ``NAME.map``.
    """
    text = str(path)
    given = Path(text).expanduser()
    bare = given.name == text
    packaged = PACKAGED_MAPS / given.name
    if bare and not packaged.is_file() and not given.suffix and (PACKAGED_MAPS / f"{text}.map").is_file():
        packaged = PACKAGED_MAPS / f"{text}.map"
    if bare and packaged.is_file():
        local = given if given.is_file() else Path(f"{text}.map") if not given.suffix else given
        if local.is_file() and local.resolve() != packaged.resolve():
            _warn_once("%s: using the packaged %s %s, not the file %s in the working folder (to use that one, "
                        "write it as a path: ./%s)", text, what, packaged, local.resolve(), local.name)
        return packaged
    if given.is_file():
        return given
    if packaged.is_file():
        return packaged
    raise MapError(f"{path}: {what} not found (neither as given nor in {PACKAGED_MAPS})")


_WARNED: set[str] = set()
"""Warnings already given in this process (a run or sweep loads a map several times: it warns once)."""


def _warn_once(message: str, *args: object) -> None:
    """log.warning(message % args), unless this process gave the same warning before."""
    text = message % args
    if text not in _WARNED:
        _WARNED.add(text)
        log.warning(text)


# --------------------------------------------------------------------------------------------------
# Random maps and configs


def random_map(size: int, density: float, seed: int, moves: int = 4) -> Grid:
    """A solvable size x size map with round(density * size^2) obstacles, start (0,0), goal at the corner.

    Obstacles are drawn by np.random.default_rng(seed) among the cells other than start and goal;
    layouts whose goal is unreachable are redrawn (same generator), at most 200 times.
    """
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 2:
        raise MapError(f"map.random.size: must be an integer >= 2, got {size!r}")
    if not 0.0 <= float(density) < 1.0:
        raise MapError(f"map.random.density: must be in [0, 1), got {density!r}")
    size = int(size)
    n = size * size
    k = min(int(round(float(density) * n)), n - 2)
    start, goal = (0, 0), (size - 1, size - 1)
    candidates = np.arange(1, n - 1)  # all cells but start (index 0) and goal (index n - 1)
    rng = np.random.default_rng(seed)
    name = f"random-{size}-{density}-{seed}"
    for _ in range(200):
        blocked = np.zeros(n, dtype=bool)
        blocked[rng.choice(candidates, size=k, replace=False)] = True
        blocked = blocked.reshape(size, size)
        if _reachable(blocked, start, goal):
            return Grid(name=name, blocked=blocked, start=start, goal=goal, moves=moves, source=name)
    raise MapError(f"{name}: no solvable map in 200 draws; density {density} is too high")


_MAP_KEYS = ("name", "layout", "file", "start", "goal", "scen", "scen_index", "scen_sample", "moves", "random",
             "perturb", "kind", "size", "seed", "pair", "corridor", "room", "density")


def _config_values(cfg: Mapping) -> dict:
    """The map config as plain Python values (missing keys None); MapError for '???' values."""
    from omegaconf import DictConfig, ListConfig, OmegaConf

    values = {}
    for key in _MAP_KEYS:
        missing = isinstance(cfg, DictConfig) and OmegaConf.is_missing(cfg, key)
        value = None if missing else cfg.get(key)
        if missing or (isinstance(value, str) and value == "???"):
            raise MapError(f"map config: map.{key} must be given (it is ???), e.g. map.{key}=...")
        if isinstance(value, (DictConfig, ListConfig)):
            value = OmegaConf.to_container(value, resolve=True)
        values[key] = value
    return values


def scenario_sample(n: int, seed: int = 0) -> list[int]:
    """A fixed, seeded order of the n scenario lines of a file: `map.scen_sample=k` takes the k-th.

    The Moving AI experiment sweeps k = 0..K-1 on every map, so each map gets its own K scenario lines
    drawn without replacement across its length buckets (the lines of a .scen file are sorted by bucket).
    """
    return [int(i) for i in np.random.default_rng(seed).permutation(n)]


def load_map(cfg: Mapping) -> Grid:
    """The Grid described by a `map` config (dict or DictConfig), with its ``map.diagonal_cost``; see
    `_load_map` and conf/map/*.yaml."""
    cost = cfg.get("diagonal_cost") if hasattr(cfg, "get") else None
    cost = "1" if cost is None else str(cost)
    grid = _load_map(cfg)
    return grid if cost == grid.diagonal_cost else dataclasses.replace(grid, diagonal_cost=cost)


def _load_map(cfg: Mapping) -> Grid:
    """The Grid described by a `map` config (dict or DictConfig); see conf/map/*.yaml.

    Exactly one of `layout` (ASCII), `file` (Moving AI .map), `random` ({size, density, seed}) or `kind`
    (a generated map, `qpp.mapgen.generate`: `size`, `seed`, `pair`, `corridor`, `room`, `density`).
    With `file`, start and goal are [row, col] lists, or, when both are null, come from line
    `scen_index` (from 0, header excluded) of the `scen` file; `scen_sample` = k instead takes the k-th
    line of `scenario_sample` (a fixed, seeded sample). A scenario's map is named ``<name>-scen<index>``, one
    with explicit start and goal ``<name>-s<r>.<c>-g<r>.<c>`` (two problems on one map never share a name;
    ``meta["family"]`` is the name alone), and a scenario's octile optimal length is recomputed by the
    planner: a line that disagrees is warned about and the planner's value kept (`Grid.optimal_length`).
    Files are found by `_resolve`. `perturb` ({seed, cells}) then flips cells of the map
    (`qpp.mapgen.perturb`).
    """
    v = _config_values(cfg)
    moves = 4 if v["moves"] is None else v["moves"]
    actions_of(moves)
    name = v["name"]
    where = f"map config '{name}'" if name else "map config"
    given = [k for k in ("layout", "file", "random", "kind") if v[k] is not None]
    if len(given) != 1:
        which = "got none; e.g. map.file=PATH.map" if not given else "got " + " and ".join(given)
        raise MapError(f"{where}: give exactly one of map.layout, map.file, map.random, map.kind ({which})")
    grid = _load_base(v, name, where, moves)
    perturb = v["perturb"]
    if perturb is not None:
        from qpp.mapgen import perturb as perturbed

        if not isinstance(perturb, Mapping) or set(perturb) != {"seed", "cells"}:
            raise MapError(f"{where}: map.perturb must be {{seed, cells}} or null, got {perturb!r}")
        grid = perturbed(grid, perturb["seed"], perturb["cells"])
    return grid


def _load_base(v: dict, name: str | None, where: str, moves: int) -> Grid:
    """`load_map` before any perturbation."""
    if v["kind"] is not None:
        from qpp.mapgen import generate

        opts = {k: v[k] for k in ("corridor", "room", "density") if v[k] is not None}
        for key in ("size", "seed", "pair"):
            if v[key] is None:
                raise MapError(f"{where}: a generated map (map.kind={v['kind']}) needs map.{key}")
        return generate(v["kind"], v["size"], v["seed"], v["pair"], moves=moves, **opts)
    if v["random"] is not None:
        rnd = v["random"]
        if not isinstance(rnd, Mapping) or set(rnd) != {"size", "density", "seed"}:
            raise MapError(f"{where}: map.random must be {{size, density, seed}}, got {rnd!r}")
        return random_map(rnd["size"], rnd["density"], rnd["seed"], moves=moves)
    if v["layout"] is not None:
        if v["start"] is not None or v["goal"] is not None or v["scen"] is not None:
            raise MapError(
                f"{where}: a layout marks start and goal with S and G; set map.start, map.goal, map.scen to null"
            )
        return parse_layout(v["layout"], name=name or "layout", source=f"{where} layout", moves=moves)

    path = _resolve(v["file"], "map file")
    blocked = read_movingai_map(path)
    name = name or path.stem
    start, goal = v["start"], v["goal"]
    if (start is None) != (goal is None):
        raise MapError(f"{where}: give both map.start and map.goal, or neither (to take them from map.scen)")
    if start is not None:
        start, goal = _as_cell(start, "map.start", where), _as_cell(goal, "map.goal", where)
        pair = f"s{start[0]}.{start[1]}-g{goal[0]}.{goal[1]}"  # two problems on one map never share a name
        return Grid(name=f"{name}-{pair}", blocked=blocked, start=start, goal=goal, moves=moves, source=str(path),
                    meta={"family": name})
    if v["scen"] is None:
        raise MapError(f"{where}: no start and goal: give map.start and map.goal, or map.scen (and map.scen_index)")
    scen_path = _resolve(v["scen"], "scenario file")
    scenarios = read_scen(scen_path)
    index = 0 if v["scen_index"] is None else v["scen_index"]
    if v["scen_sample"] is not None:
        k = v["scen_sample"]
        if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < len(scenarios):
            raise MapError(f"{scen_path}: scenario sample {k} out of range 0..{len(scenarios) - 1}")
        index = scenario_sample(len(scenarios))[k]
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(scenarios):
        raise MapError(f"{scen_path}: scenario index {index} out of range 0..{len(scenarios) - 1}")
    sc = scenarios[index]
    h, w = blocked.shape
    if (sc.width, sc.height) != (w, h):
        raise MapError(
            f"{_where(scen_path, sc.line)}: scenario is for a {sc.width} x {sc.height} map ({sc.map}), "
            f"but {path.name} is {w} x {h} (width x height)"
        )
    _check_problem(blocked, sc.start, sc.goal, _where(scen_path, sc.line), moves=moves)
    length = scenario_length(blocked, sc, scen_path)
    return Grid(
        name=f"{name}-scen{index}", blocked=blocked, start=sc.start, goal=sc.goal, moves=moves, source=str(path),
        optimal_length=length, meta={"family": name, "scen.index": index, "scen.optimal_length": sc.optimal_length},
    )


def content_keyed(config: Mapping[str, Any]) -> dict[str, Any]:
    """A plain config with its maps (``map``, ``experiment.transfer.source``) keyed by contents: each map's
    ``file`` and ``scen`` paths replaced by ``digest``, `Grid.digest` (cells, start, goal, moves, diagonal
    cost, the scenario line's length), and ``maps`` (a folder to sweep) dropped. What the run key hashes
    (issue 13): an edited map file is a new run, a moved one is not. A map that does not load is kept as
    given (it never makes a run)."""

    def keyed(node: Any) -> Any:
        if not isinstance(node, Mapping) or not node:
            return node
        try:
            grid = load_map(node)
        except MapError:
            return dict(node)
        out = {k: v for k, v in node.items() if k not in ("file", "scen")}
        out["digest"] = grid.digest()
        return out

    out = {k: v for k, v in config.items() if k != "maps"}
    out["map"] = keyed(out.get("map"))
    experiment = out.get("experiment")
    transfer = experiment.get("transfer") if isinstance(experiment, Mapping) else None
    if isinstance(transfer, Mapping) and "source" in transfer:
        out["experiment"] = {**experiment, "transfer": {**transfer, "source": keyed(transfer["source"])}}
    return out


def scenario_length(blocked: np.ndarray, sc: Scenario, scen_path: str | Path) -> float:
    """The planner's octile optimal length of a scenario line (8 moves, no corner cutting, what a .scen
    length means); a line whose own length differs by more than 1e-4 is warned about (issue 13)."""
    from qpp.planning import astar_octile

    plan = astar_octile(Grid("scenario", blocked, sc.start, sc.goal, moves=8, source=str(scen_path)))
    assert plan is not None  # _check_problem: reachable, the same with 4 and 8 moves
    if abs(plan.length - sc.optimal_length) > 1e-4:
        _warn_once("%s: the scenario's optimal length %.8f disagrees with the planner's %.8f (start %s, goal %s, "
                    f"{CELLS}); using the planner's", _where(scen_path, sc.line), sc.optimal_length,
                    plan.length, sc.start, sc.goal)
    return float(plan.length)


# --------------------------------------------------------------------------------------------------
# Command line


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line on stderr, exit 2
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _check(args: argparse.Namespace) -> int:
    from qpp.planning import shortest_path

    args.map = _resolve(args.map, "map file")
    if args.scen is not None:
        args.scen = _resolve(args.scen, "scenario file")
    blocked = read_movingai_map(args.map)
    h, w = blocked.shape
    n_free = int((~blocked).sum())
    print(f"{args.map}: {h} x {w} (height x width), {h * w} cells, {n_free} free, {h * w - n_free} blocked")
    if args.scen is None:
        return 0
    moves = args.moves or 8
    scenarios = read_scen(args.scen)
    for sc in scenarios:
        if (sc.width, sc.height) != (w, h):
            raise MapError(f"{_where(args.scen, sc.line)}: scenario is for a {sc.width} x {sc.height} map, "
                           f"but {args.map} is {w} x {h}")
    base: Grid | None = None
    mismatches: list[str] = []
    for sc in scenarios:
        try:
            if base is None:
                base = Grid("check", blocked, sc.start, sc.goal, moves=moves, source=str(args.map))
                grid = base
            else:
                grid = base.with_start_goal(sc.start, sc.goal)
        except MapError as e:
            mismatches.append(f"  {_where(args.scen, sc.line)}: {str(e).split(': ', 1)[-1]}")
            continue
        plan = shortest_path(grid)
        got = math.inf if plan is None else plan.length
        if not abs(got - sc.optimal_length) < 1e-4:
            mismatches.append(
                f"  {_where(args.scen, sc.line)}: start {sc.start} goal {sc.goal} ({CELLS}): "
                f"scenario {sc.optimal_length:.8f}, planner {got:.8f}"
            )
    planner = "octile A*" if moves == 8 else "BFS"
    print(
        f"{args.scen}: {len(scenarios)} scenarios, {len(scenarios) - len(mismatches)} match the {planner} "
        f"optimal length ({moves} moves), {len(mismatches)} mismatch"
    )
    for line in mismatches[:5]:
        print(line)
    if len(mismatches) > 5:
        print(f"  ... and {len(mismatches) - 5} more")
    return 1 if mismatches else 0


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m qpp.maps check FILE.map [--scen FILE.scen] [--moves 4|8]`; exit 0 ok, 1 mismatch, 2 bad input."""
    from qpp import solve
    parser = _Parser(prog="python -m qpp.maps", description="Check Moving AI maps and scenarios.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    check = sub.add_parser("check", help="print a map's size; with --scen, verify the scenario lengths")
    check.add_argument("map", help="Moving AI .map file, or a packaged map's name (maze-32-32-2); ./NAME.map for "
                       "a file in the working folder of a packaged map's name")
    check.add_argument("--scen", help="Moving AI .scen file for this map (bare names: also qpp/data/maps/)")
    check.add_argument("--moves", type=int, choices=(4, 8), help="4 (BFS) or 8 (octile A*; default with --scen)")
    solve.add_subcommand(sub)  # python -m qpp.maps solve MAP ... (qpp/solve.py)
    args = parser.parse_args(argv)
    if args.command == "solve":
        return solve.run(args)
    try:
        return _check(args)
    except MapError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
