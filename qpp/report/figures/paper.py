"""The paper's figures: Figure 1 (the maps), Figure 2 (episodes to convergence per run) and Figures 3-5 (the
same beside steps per episode), docs/readings.md §6."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from qpp.report.figures.base import figure, mean_band, palette, style
from qpp.report.runs import OUTCOME_CONVERGED
from qpp.tracking import schema

__all__ = ["MIN_RUNS", "maps", "per_run", "steps_curve", "still_training", "table_figure"]


def _nudged(values: Sequence[float], span: float, gap: float = 0.045) -> list[float]:
    """Label heights for `values` (in axis units of `span`): kept apart by at least `gap` of the span, in order."""
    order = np.argsort(values)
    out = [float(v) for v in values]
    for a, b in zip(order, order[1:]):
        if out[b] - out[a] < gap * span:
            mid = (out[a] + out[b]) / 2
            out[a], out[b] = mid - gap * span / 2, mid + gap * span / 2
    return out


def _wrapped(name: str, width: int = 14) -> str:
    """A long preset or label on several lines (tick labels side by side): broken before a label's ``[`` and after
    a space; a part still longer than `width` also after its underscores (``q_pathnum[alpha=0.25]`` becomes
    ``q_pathnum`` over ``[alpha=0.25]``, not ``q_`` over ``pathnum[...``)."""
    parts = [p for p in re.split(r"(?<= )|(?=\[)", name) if p]
    pieces = [q for p in parts for q in (re.split(r"(?<=_)", p) if len(p) > width else [p])]
    lines, line = [], ""
    for piece in pieces:
        if line and len(line) + len(piece) > width:
            lines.append(line.rstrip())
            line = ""
        line += piece
    return "\n".join([*lines, line.rstrip()])


def per_run(ax: Any, runs: pd.DataFrame, order: Sequence[str], title: str,
            paper_means: Mapping[str, float] | None = None, value: str = "episodes") -> Any:
    """Episodes to convergence per preset: one point per run (seed) over a box of the converged runs, censored
    runs as crosses at their cap, and our mean (filled diamond) beside the paper's (hollow diamond), labelled.

    `runs` has columns preset, seed, outcome and `value`; a log axis when the runs span more than 20x.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    colours = palette(order)
    data = runs[runs["preset"].isin(order)]
    done = data[data["outcome"] == OUTCOME_CONVERGED]
    cens = data[data["outcome"] == "censored"]
    gen = np.random.default_rng(0)
    values = {p: pd.to_numeric(done.loc[done["preset"] == p, value], errors="coerce").dropna().to_numpy(float)
              for p in order}
    caps = {p: pd.to_numeric(cens.loc[cens["preset"] == p, "censor_at"], errors="coerce").dropna().to_numpy(float)
            for p in order}
    pos = np.arange(len(order))
    filled = [i for i, p in enumerate(order) if values[p].size]
    if filled:
        boxes = ax.boxplot([values[order[i]] for i in filled], positions=pos[filled], widths=0.42, whis=(0, 100),
                           patch_artist=True, showfliers=False, zorder=2,
                           medianprops={"color": "0.25", "linewidth": 1.2}, whiskerprops={"color": "0.55"},
                           capprops={"color": "0.55"}, boxprops={"edgecolor": "0.55"})
        for patch, i in zip(boxes["boxes"], filled):
            patch.set_facecolor((*colours[order[i]][:3], 0.18))
    for i, p in enumerate(order):
        v = values[p]
        if v.size:
            ax.scatter(i + gen.uniform(-0.15, 0.15, v.size), v, s=16, color=colours[p], alpha=0.8, zorder=3,
                       linewidths=0)
        c = caps[p]
        if c.size:
            ax.scatter(i + gen.uniform(-0.15, 0.15, c.size), c, marker="x", s=36, color=colours[p], linewidths=1.4,
                       zorder=4)
    everything = np.concatenate([*values.values(), *caps.values(),
                                 np.asarray([m for m in (paper_means or {}).values()], dtype=float)] or [[]])
    everything = everything[np.isfinite(everything) & (everything > 0)]
    log = bool(everything.size and everything.max() / everything.min() > 20)
    if log:
        ax.set_yscale("log")
    marks = []  # (x, y, text, colour) of the means, labelled right of their markers
    for i, p in enumerate(order):
        if values[p].size:
            ours = float(values[p].mean())
            ax.scatter([i + 0.3], [ours], marker="D", s=42, color=colours[p], edgecolor="black", linewidths=0.8,
                       zorder=6)
            marks.append((i + 0.3, ours, f"ours {ours:.1f}"))
        if paper_means and p in paper_means:
            paper = float(paper_means[p])
            ax.scatter([i + 0.3], [paper], marker="D", s=42, facecolors="white", edgecolors=colours[p],
                       linewidths=1.6, zorder=6)
            marks.append((i + 0.3, paper, f"paper {paper:.1f}"))
    if marks:
        lo, hi = ax.get_ylim()
        tr = np.log10 if log else (lambda x: x)
        heights = _nudged([tr(y) for _, y, _ in marks], tr(hi) - tr(lo))
        for (x, _, text), h in zip(marks, heights):
            ax.annotate(text, (x, 10 ** h if log else h), xytext=(7, 0), textcoords="offset points", va="center",
                        fontsize=7.5, zorder=7)
    labels = []
    for p in order:
        n = int((data["preset"] == p).sum())
        name = _wrapped(p)
        labels.append(f"{name}\n{values[p].size}/{n} converged" + (f"\n{caps[p].size} censored" if caps[p].size else ""))
    ax.set_xticks(pos, labels)
    ax.set_xlim(-0.6, len(order) - 0.1)
    handles = [Line2D([], [], color="0.35", marker="o", linestyle="", markersize=4, label="one run (seed)"),
               Patch(facecolor="0.85", edgecolor="0.55", label="converged runs: quartiles, min-max")]
    if any(c.size for c in caps.values()):
        handles.append(Line2D([], [], color="0.35", marker="x", linestyle="", label="censored run, at its cap"))
    handles.append(Line2D([], [], color="0.35", marker="D", markeredgecolor="black", linestyle="",
                          label="our mean (converged runs)"))
    if paper_means:
        handles.append(Line2D([], [], color="white", marker="D", markeredgecolor="0.35", markeredgewidth=1.6,
                              linestyle="", label="the paper's mean"))
    ax.legend(handles=handles, fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, frameon=False)
    ax.set_xlabel("")
    ax.set_ylabel("episodes to convergence" + (" (log)" if log else ""))
    ax.set_title(title, fontsize=10)
    return ax


MIN_RUNS = 5
"""Steps-per-episode curves end where fewer runs than this are still training (their mean says little)."""


def still_training(series: Mapping[str, pd.Series], stops: Mapping[str, float] | None) -> dict[str, pd.Series]:
    """Each run's series up to the episode it stopped training at: its convergence episode (a converged run), its
    cap (a censored run), else its last logged episode. A run counts as still training at episode e when e is at
    most that episode, so the count at e is the number of runs that had not converged before e."""
    out = {}
    for run_id, s in series.items():
        stop = (stops or {}).get(run_id)
        out[run_id] = s[s.index <= stop] if stop is not None and np.isfinite(stop) else s
    return out


def steps_curve(ax: Any, curves: Mapping[str, Mapping[str, pd.Series]], representative: Mapping[str, str] | None,
                order: Sequence[str], title: str, min_runs: int = MIN_RUNS,
                stops: Mapping[str, float] | None = None, legend: bool = True) -> Any:
    """Steps per episode against episode: per preset the mean over the runs still training with a 95% band,
    cut where fewer than `min_runs` remain, and on a second axis how many runs are still training.

    `curves[preset][run_id]` is a run's series; `stops[run_id]` the episode it stopped training at
    (`still_training`: its convergence episode, or its cap when censored), so the mean and the count at
    episode e are over the runs that had not converged before e. `representative` is not drawn (kept for
    callers). The legend goes below the axes, outside the curves.
    """
    colours = palette(order)
    drawn = False
    counts = ax.twinx()
    counts.grid(False)
    for preset in order:
        runs = still_training(curves.get(preset) or {}, stops)
        runs = {k: v for k, v in runs.items() if len(v)}
        if not runs:
            continue
        band = mean_band(runs)
        need = min(min_runs, len(runs))
        keep = band["n"] >= need
        last = int(band.index[keep][-1]) if keep.any() else None
        part = band[keep]
        x = part.index.to_numpy()
        cut = (f", cut after episode {last} (then fewer than {need} runs)"
               if last is not None and last < int(band.index[-1]) else "")
        ax.plot(x, part["mean"], color=colours[preset], linewidth=1.6,
                label=f"{preset}: mean of the runs not yet converged, 95% band{cut}")
        ax.fill_between(x, part["lo"], part["hi"], color=colours[preset], alpha=0.25, linewidth=0)
        counts.step(band.index, band["n"], where="post", color=colours[preset], linewidth=1.0, alpha=0.55,
                    linestyle=(0, (1, 1)), label=f"{preset}: runs not yet converged (of {len(runs)})")
        drawn = True
    if drawn:
        ax.set_yscale("log")
        lines = ax.get_legend_handles_labels()
        more = counts.get_legend_handles_labels()
        if legend:
            ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=7, loc="upper center",
                      bbox_to_anchor=(0.5, -0.16), ncol=1, frameon=False)
        from matplotlib.ticker import MaxNLocator

        counts.set_ylim(0, None)
        counts.yaxis.set_major_locator(MaxNLocator(integer=True))
        counts.set_ylabel("runs not yet converged (dotted)")
    else:
        counts.set_visible(False)
        ax.text(0.5, 0.5, "no steps series logged", ha="center", va="center", transform=ax.transAxes)
    ax.set_zorder(counts.get_zorder() + 1)  # the means above the counts
    ax.patch.set_visible(False)
    ax.set_xlabel(schema.EPISODE)
    ax.set_ylabel("steps in the episode (log)")
    ax.set_title(title, fontsize=10)
    return ax


def table_figure(runs: pd.DataFrame, order: Sequence[str], title_a: str, paper_means: Mapping[str, float],
                 curves: Mapping[str, Mapping[str, pd.Series]] | None = None,
                 representative: Mapping[str, str] | None = None, title_b: str = "", suptitle: str = "",
                 stops: Mapping[str, float] | None = None) -> Any:
    """Figure 2 (one panel: per-run episodes) or Figures 3-5 ((a) per-run episodes, (b) steps per episode)."""
    with style():
        if curves is None:
            fig, ax = figure(8.0, 4.6)
            per_run(ax, runs, order, title_a, paper_means)
        else:
            fig, (ax_a, ax_b) = figure(13.0, 5.4, 1, 2)
            per_run(ax_a, runs, order, "(a) " + title_a, paper_means)
            steps_curve(ax_b, curves, representative or {}, order, "(b) " + title_b, stops=stops)
        if suptitle:
            fig.suptitle(suptitle, fontsize=11)
    return fig


def maps(panels: Sequence[tuple[Any, Mapping[str, Sequence[tuple[int, int]] | None], str]], suptitle: str) -> Any:
    """Figure 1: each panel (grid, {label: path}, title) drawn with `qpp.plots.draw_grid`."""
    from qpp.plots import draw_grid

    with style():
        fig, axes = figure(5.6 * len(panels), 6.4, 1, len(panels))
        axes = np.atleast_1d(axes)
        for ax, (grid, paths, title) in zip(axes, panels):
            ax.grid(False)
            draw_grid(ax, grid, paths, title=title)
        fig.suptitle(suptitle, fontsize=11)
    return fig
