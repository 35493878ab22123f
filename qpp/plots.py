"""Map and path drawings (the paper's Figure 1): obstacles, start, goal, and any number of labelled paths.

`draw_grid` draws onto a given matplotlib Axes (the report stage composes its own figures with it);
`save_path_png` writes the per-run ``path.png`` artifact. Nothing here touches pyplot or the global
matplotlib backend: figures are created with the Agg canvas inside the functions, so importing this
module has no side effects and it is safe in worker processes without a display.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from qpp.maps import Grid

__all__ = ["PATH_STYLES", "draw_grid", "new_figure", "q_values", "save_path_png", "save_q_heatmap_png"]

Cell = tuple[int, int]

PATH_STYLES: tuple[dict[str, Any], ...] = (
    {"color": "#1f77b4", "linestyle": "-", "linewidth": 2.2},
    {"color": "#ff7f0e", "linestyle": "--", "linewidth": 2.0},
    {"color": "#2ca02c", "linestyle": ":", "linewidth": 2.0},
    {"color": "#d62728", "linestyle": "-.", "linewidth": 1.8},
    {"color": "#9467bd", "linestyle": "-", "linewidth": 1.5},
)
"""Line styles of the paths, in the order of the `paths` mapping."""


def draw_grid(
    ax: Any,
    grid: Grid,
    paths: Mapping[str, Sequence[Cell] | None] | None = None,
    *,
    title: str | None = None,
    markers: Mapping[str, Sequence[Cell]] | None = None,
    legend: bool = True,
    gridlines: bool | None = None,
    values: Any = None,
    cmap: str = "viridis",
    value_range: tuple[float, float] | None = None,
) -> Any:
    """Draw `grid` on `ax`: free cells white, obstacles dark, start (green S) and goal (red G).

    `paths` maps a legend label to a list of (row, col) cells, start first; each is drawn through the
    cell centres, slightly offset from the others so that overlapping paths stay visible. A None or empty
    path is listed in the legend as "(none)". `markers` maps a label to cells drawn as dots (for example
    the sub-targets). Row 0 is at the top, as in docs/readings.md §1. `values` (an H x W array) colours the free cells with
    `cmap` instead of white, over `value_range` (default: their range; the image is ``ax.images[0]``, for a colour
    bar). Returns `ax`.
    """
    import numpy as np
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D

    H, W = grid.H, grid.W
    extent = (-0.5, W - 0.5, H - 0.5, -0.5)
    if values is None:
        ax.imshow(grid.blocked.astype(float), cmap=ListedColormap(["#ffffff", "#3b3b3b"]), vmin=0, vmax=1,
                  origin="upper", interpolation="nearest", extent=extent)
    else:
        from matplotlib import colormaps

        shown = np.ma.masked_array(np.asarray(values, dtype=float), mask=grid.blocked)
        lo, hi = value_range if value_range is not None else (None, None)
        ax.imshow(shown, cmap=colormaps[cmap].with_extremes(bad="#3b3b3b"), vmin=lo, vmax=hi, origin="upper",
                  interpolation="nearest", extent=extent)
    if gridlines is None:
        gridlines = max(H, W) <= 64
    if gridlines:  # one LineCollection: minor ticks would cost an artist per cell border
        from matplotlib.collections import LineCollection

        borders = [[(x, -0.5), (x, H - 0.5)] for x in np.arange(-0.5, W, 1)]
        borders += [[(-0.5, y), (W - 0.5, y)] for y in np.arange(-0.5, H, 1)]
        ax.add_collection(LineCollection(borders, colors="#d0d0d0", linewidths=0.4, zorder=1))
    step = max(1, round(max(H, W) / 10))
    ax.set_xticks(range(0, W, step))
    ax.set_yticks(range(0, H, step))
    ax.set_xlim(-0.5, W - 0.5)
    ax.set_ylim(H - 0.5, -0.5)
    ax.set_aspect("equal")

    handles = []
    paths = dict(paths or {})
    n = len(paths)
    for i, (label, cells) in enumerate(paths.items()):
        style = dict(PATH_STYLES[i % len(PATH_STYLES)])
        if not cells:
            handles.append(Line2D([], [], label=f"{label} (none)", **style))
            continue
        offset = 0.0 if n == 1 else (i - (n - 1) / 2) * min(0.18, 0.5 / n)
        xs = [c + offset for _, c in cells]
        ys = [r + offset for r, _ in cells]
        steps = len(cells) - 1
        (line,) = ax.plot(xs, ys, label=f"{label} ({steps} steps)", zorder=3 + i, solid_capstyle="round",
                          **style)
        handles.append(line)
    for j, (label, cells) in enumerate((markers or {}).items()):
        if cells:
            pts = ax.scatter([c for _, c in cells], [r for r, _ in cells], s=30, marker="o",
                             color=PATH_STYLES[(n + j) % len(PATH_STYLES)]["color"], edgecolor="black",
                             linewidth=0.5, zorder=8, label=label)
            handles.append(pts)
    size = 9 if max(H, W) <= 40 else 6
    for (r, c), text, color in ((grid.start, "S", "#2ca02c"), (grid.goal, "G", "#d62728")):
        ax.scatter([c], [r], s=size * 22, marker="s", color=color, edgecolor="black", zorder=10)
        ax.annotate(text, (c, r), ha="center", va="center", color="white", fontsize=size * 0.8,
                    fontweight="bold", zorder=11)
    if title:
        ax.set_title(title, fontsize=10)
    if legend and handles:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.06), ncol=min(len(handles), 3),
                  fontsize=8, frameon=False)
    return ax


def new_figure(width: float = 5.5, height: float = 6.0, nrows: int = 1, ncols: int = 1,
               layout: str | None = "constrained") -> tuple[Any, Any]:
    """A (Figure, Axes) pair on the Agg canvas, without pyplot (no global backend change, no leaks)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout=layout)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols)
    return fig, axes


def save_path_png(
    path: str | Path,
    grid: Grid,
    learned: Sequence[Cell] | None,
    optimal: Sequence[Cell] | None,
    *,
    title: str | None = None,
    markers: Mapping[str, Sequence[Cell]] | None = None,
    dpi: int = 110,
) -> Path:
    """Write a PNG of `grid` with the `learned` greedy path and the `optimal` reference path; return its path.

    Rendered with the Agg backend, set here (a private Figure canvas) and never at import.
    """
    fig, ax = new_figure(layout=None)  # fixed margins: a constrained layout costs ~40% more per run
    fig.subplots_adjust(left=0.08, right=0.97, top=0.94, bottom=0.1)
    draw_grid(ax, grid, {"learned": learned, "optimal": optimal}, title=title or grid.name, markers=markers)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, pil_kwargs={"compress_level": 1})  # zlib level 1: 3x faster, ~20% larger
    return out


def q_values(grid: Grid, q_table: Any) -> Any:
    """max_a Q(s, a) per cell as an H x W array (state index r * W + c; blocked cells NaN)."""
    import numpy as np

    q = np.asarray(q_table, dtype=float).reshape(grid.H * grid.W, -1)
    v = q.max(axis=1).reshape(grid.H, grid.W)
    return np.where(grid.blocked, np.nan, v)


def save_q_heatmap_png(
    path: str | Path,
    grid: Grid,
    q_table: Any,
    learned: Sequence[Cell] | None,
    *,
    title: str | None = None,
    dpi: int = 110,
) -> Path:
    """Write a PNG of max_a Q per cell (colour, blocked cells dark) with the `learned` greedy path; return its path.

    The per-run ``q_values.png`` artifact beside ``q_table.npy`` (which MLflow's UI cannot preview). Drawn
    only when asked (it is not on a run's default path: ~0.1 s a run).
    """
    import numpy as np

    values = q_values(grid, q_table)
    finite = values[np.isfinite(values)]
    # the 2nd..98th percentile: the few cells next to the goal would otherwise take the whole colour range
    lo, hi = (np.percentile(finite, [2, 98]) if finite.size else (0.0, 1.0))
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    fig, ax = new_figure(width=6.8, layout=None)
    fig.subplots_adjust(left=0.07, right=0.8, top=0.94, bottom=0.1)
    draw_grid(ax, grid, {"greedy path": learned}, title=title or f"{grid.name}: max_a Q per cell",
              values=values, value_range=(float(lo), float(hi)), gridlines=False)
    cax = fig.add_axes((0.82, 0.2, 0.025, 0.65))
    fig.colorbar(ax.images[0], cax=cax, extend="both", label="max_a Q(s, a), 2nd-98th percentile")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, pil_kwargs={"compress_level": 1})
    return out
