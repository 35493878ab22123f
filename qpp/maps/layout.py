"""ASCII layouts (``.`` free, ``#`` blocked, ``S`` start, ``G`` goal), as used by our own maps env1 and env2 in
``conf/map/``: `parse_layout` reads one into a validated `Grid`, `Grid.to_layout` writes one."""

from __future__ import annotations

import numpy as np

from qpp.maps.grid import CELLS, Grid, MapError, reachable, where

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
                f"{where(source, ln)}: row has {len(line)} characters, the first row "
                f"(line {numbered[0][0]}) has {width}"
            )
        for c, ch in enumerate(line):
            if ch not in LAYOUT_CHARS:
                raise MapError(
                    f"{where(source, ln, c + 1)}: unknown character {ch!r} (use . free, # blocked, S start, G goal)"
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
                f"{where(source, found[1][2], found[1][3])}: several {what}s '{ch}' (at line:column {places})")
    start, goal = starts[0][:2], goals[0][:2]
    if not reachable(blocked, start, goal):
        ln, col = goals[0][2:]
        raise MapError(f"{where(source, ln, col)}: goal {goal} is unreachable from start {start} with {moves} moves "
                       f"({CELLS})")
    return Grid(name=name, blocked=blocked, start=start, goal=goal, moves=moves, source=source)
