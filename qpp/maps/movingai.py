"""The Moving AI benchmark formats (Sturtevant 2012, https://movingai.com/benchmarks/formats.html): `.map` files
(`read_movingai_map`) and `.scen` files (`read_scen`), and how a name or path finds one (`resolve`: the packaged
copies in ``qpp/data/maps/`` by bare name)."""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from qpp.maps.grid import MapError, where

log = logging.getLogger("qpp.maps")

PACKAGED_MAPS = Path(__file__).resolve().parent.parent / "data" / "maps"
"""Folder of the packaged Moving AI maps and scenarios; `load_map` looks up bare names here."""


MOVINGAI_CHARS = {".": False, "G": False, "S": False, "@": True, "O": True, "T": True, "W": True}
"""Moving AI terrain and whether we treat it as blocked.

'.' and 'G' are ground, 'S' is swamp (passable); '@' and 'O' are out of bounds, 'T' trees.
'W' (water, enterable only from water) is treated as blocked: our agent walks on ground only.
"""


def read_text(path: Path) -> str:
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
        raise MapError(f"{where(path, ln)}: expected '{key} N' with N a positive integer, got {line!r}")
    return int(parts[1])


def read_movingai_map(path: str | Path) -> np.ndarray:
    """The (H, W) blocked array of a Moving AI .map file (see MOVINGAI_CHARS; water is blocked).

    Header: 'type octile', 'height H', 'width W', 'map', then H rows of W characters.
    """
    path = Path(path)
    lines = read_text(path).split("\n")
    lines = [line.rstrip("\r") for line in lines]
    while lines and not lines[-1].strip():
        lines.pop()

    def header(i: int) -> str:
        if i >= len(lines):
            raise MapError(f"{where(path, i + 1)}: file ends inside the header (expected 'type octile', "
                           "'height H', 'width W', 'map')")
        return lines[i].strip()

    first = header(0)
    if first.split()[:1] != ["type"]:
        raise MapError(f"{where(path, 1)}: not a Moving AI map: expected 'type octile', got {first[:40]!r}")
    if first.split() != ["type", "octile"]:
        raise MapError(f"{where(path, 1)}: unsupported map type {first!r} (only 'type octile')")
    height = _header_int(path, 2, header(1), "height")
    width = _header_int(path, 3, header(2), "width")
    if header(3) != "map":
        raise MapError(f"{where(path, 4)}: expected 'map', got {header(3)[:40]!r}")
    rows = lines[4:]
    if not rows:
        raise MapError(f"{where(path, 4)}: no map rows after 'map' (header says height {height})")
    if len(rows) != height:
        first_row, last_row = 5, 4 + len(rows)
        raise MapError(
            f"{where(path, 2)}: header says height {height}, but the file has {len(rows)} map rows "
            f"(lines {first_row}..{last_row})"
        )
    lengths = {len(row) for row in rows}
    if len(lengths) == 1 and width not in lengths:
        raise MapError(
            f"{where(path, 3)}: header says width {width}, but every map row has {lengths.pop()} characters"
        )
    blocked = np.zeros((height, width), dtype=bool)
    for r, row in enumerate(rows):
        ln = r + 5
        if len(row) != width:
            raise MapError(f"{where(path, ln)}: row has {len(row)} characters, expected width {width}")
        for c, ch in enumerate(row):
            if ch not in MOVINGAI_CHARS:
                raise MapError(f"{where(path, ln, c + 1)}: unknown map character {ch!r} (known: . G S @ O T W)")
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
    lines = read_text(path).split("\n")
    head = lines[0].strip().split()
    if len(head) != 2 or head[0] != "version":
        raise MapError(f"{where(path, 1)}: not a Moving AI scenario file: expected 'version 1', got {lines[0][:40]!r}")
    try:
        float(head[1])
    except ValueError:
        raise MapError(f"{where(path, 1)}: bad version {head[1]!r}") from None
    out: list[Scenario] = []
    names = "bucket map width height start_x start_y goal_x goal_y optimal_length"
    for i, raw in enumerate(lines[1:]):
        ln = i + 2
        line = raw.rstrip("\r")
        if not line.strip():
            continue
        fields = line.split("\t") if "\t" in line else line.split()
        if len(fields) != 9:
            raise MapError(f"{where(path, ln)}: expected 9 tab-separated fields ({names}), got {len(fields)}")
        try:
            bucket, width, height, sx, sy, gx, gy = (int(fields[k]) for k in (0, 2, 3, 4, 5, 6, 7))
        except ValueError:
            raise MapError(f"{where(path, ln)}: bucket, width, height and coordinates must be integers") from None
        try:
            length = float(fields[8])
        except ValueError:
            raise MapError(f"{where(path, ln)}: optimal_length {fields[8]!r} is not a number") from None
        if not math.isfinite(length) or length < 0:
            raise MapError(f"{where(path, ln)}: optimal_length {fields[8]!r} must be finite and >= 0")
        if width <= 0 or height <= 0:
            raise MapError(f"{where(path, ln)}: map size {width} x {height} must be positive")
        for what, x, y in (("start", sx, sy), ("goal", gx, gy)):
            if not (0 <= x < width and 0 <= y < height):
                raise MapError(
                    f"{where(path, ln)}: {what} x={x} y={y} is outside the line's own {width} x {height} map"
                )
        out.append(Scenario(bucket, fields[1], width, height, (sy, sx), (gy, gx), length, line=ln))
    if not out:
        raise MapError(f"{path}: no scenario lines after the 'version' header")
    return out


def resolve(path: str | Path, what: str) -> Path:
    """The file a map config or the CLI names (a local file never shadows a packaged one silently).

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
            warn_once("%s: using the packaged %s %s, not the file %s in the working folder (to use that one, "
                       "write it as a path: ./%s)", text, what, packaged, local.resolve(), local.name)
        return packaged
    if given.is_file():
        return given
    if packaged.is_file():
        return packaged
    raise MapError(f"{path}: {what} not found (neither as given nor in {PACKAGED_MAPS})")


_WARNED: set[str] = set()
"""Warnings already given in this process (a run or sweep loads a map several times: it warns once)."""


def warn_once(message: str, *args: object) -> None:
    """log.warning(message % args), unless this process gave the same warning before."""
    text = message % args
    if text not in _WARNED:
        _WARNED.add(text)
        log.warning(text)
