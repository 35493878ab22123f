"""What every figure of the report shares: seaborn's style, a figure on its own Agg canvas, one colour per
preset, the mean band over runs, and `save` (a PNG at DPI).

Each figure function returns a matplotlib Figure drawn on its own Agg canvas (`qpp.plots.new_figure`): no
pyplot, no change of the global backend, nothing at import. Styles are seaborn's, applied inside the
functions (`style`), so the caller's matplotlib settings are left alone.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["DPI", "figure", "mean_band", "palette", "panel_grid", "save", "style"]

DPI = 120


@contextlib.contextmanager
def style():
    """Seaborn's whitegrid style and notebook context, for the figures made inside the block."""
    import seaborn as sns

    with sns.axes_style("whitegrid"), sns.plotting_context("notebook", font_scale=0.85):
        yield


def figure(width: float, height: float, nrows: int = 1, ncols: int = 1):
    from qpp.plots import new_figure

    return new_figure(width, height, nrows, ncols)


def panel_grid(n: int, max_cols: int, panel_width: float, panel_height: float):
    """(Figure, flat array of n Axes) on a grid of at most `max_cols` columns; cells beyond n are hidden."""
    ncols = min(n, max_cols)
    nrows = math.ceil(n / ncols)
    fig, axes = figure(panel_width * ncols, panel_height * nrows, nrows, ncols)
    axes = np.atleast_1d(axes).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes[:n]


def palette(presets: Sequence[str]) -> dict[str, Any]:
    """One colour per preset (seaborn's colour-blind palette)."""
    import seaborn as sns

    colours = sns.color_palette("colorblind", max(len(presets), 1))
    return {p: colours[i % len(colours)] for i, p in enumerate(presets)}


def save(fig: Any, path: str | Path, dpi: int = DPI) -> Path:
    """Write `fig` as a PNG."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, format="png", bbox_inches="tight", pad_inches=0.15)
    return out


def mean_band(series: Mapping[str, pd.Series]) -> pd.DataFrame:
    """Per episode: mean, 95% normal interval of the mean, and n over the runs still training."""
    matrix = pd.concat(list(series.values()), axis=1)
    n = matrix.notna().sum(axis=1)
    mean = matrix.mean(axis=1)
    se = matrix.std(axis=1, ddof=1) / np.sqrt(n)
    half = 1.96 * se.where(n >= 2)
    floor = float(matrix.min().min()) if matrix.notna().any().any() else 0.0
    lo = (mean - half).clip(lower=floor) if floor > 0 else mean - half  # a log axis cannot show <= 0
    return pd.DataFrame({"mean": mean, "lo": lo, "hi": mean + half, "n": n})
