"""The comparison engine's figures: per-run strip and box of episodes to convergence and steps-per-episode curves,
one panel per group (map or map family), and the across-maps figure (performance profiles, IQM, probability of
improvement), and the Pareto figure of the cost axes (episodes against Q updates, classes marked). Facets wrap at `MAX_COLUMNS` so that no figure is wider than about 2,000 px at the report's DPI.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from qpp.report.figures.base import DPI, figure, palette, panel_grid, style
from qpp.report.figures.paper import per_run, steps_curve

__all__ = ["CLASS_MARKERS", "MAX_COLUMNS", "MAX_WIDTH_PX", "across_figure", "curves_panels", "episodes_panels",
           "drawable", "pareto_figure"]

MAX_COLUMNS = 2
"""Panels per row of a facetted figure."""
MAX_WIDTH_PX = 2000
"""The widest figure the report draws, in pixels (at `DPI`)."""
_PANEL_W = min(8.0, MAX_WIDTH_PX / DPI / MAX_COLUMNS - 0.3)


def _panel_width(labels: int) -> float:
    return min(_PANEL_W, max(6.0, 1.5 * labels + 2.0))


def episodes_panels(groups: Mapping[str, pd.DataFrame], order: Sequence[str], title: str) -> Any:
    """One panel per group: every run's episodes to convergence over a box of the converged runs, censored runs as
    crosses at their cap, "k/N converged" under each label (`per_run`). `groups[name]` has columns label,
    outcome, episodes, censor_at, seed."""
    with style():
        width = _panel_width(len(order))
        fig, axes = panel_grid(len(groups), MAX_COLUMNS, width, 5.0)
        for ax, (name, runs) in zip(axes, groups.items()):
            present = [x for x in order if (runs["label"] == x).any()]
            per_run(ax, runs.assign(preset=runs["label"]), present, f"{name} (n={len(runs)} runs)")
        fig.suptitle(title, fontsize=11)
    return fig


def curves_panels(groups: Mapping[str, Mapping[str, Mapping[str, pd.Series]]], stops: Mapping[str, float],
                  order: Sequence[str], title: str) -> Any:
    """One panel per group: steps per episode, the mean over the runs not yet converged and how many they are
    (`steps_curve`), each run cut at its convergence episode (or cap) `stops[run_id]`."""
    with style():
        fig, axes = panel_grid(len(groups), MAX_COLUMNS, 7.6, 5.6)
        for ax, (name, curves) in zip(axes, groups.items()):
            present = [x for x in order if x in curves]
            steps_curve(ax, curves, None, present, name, stops=stops)
        fig.suptitle(title, fontsize=11)
    return fig


def across_figure(result: Any, title: str) -> Any:
    """(a) performance profiles: the fraction of runs whose speed-up over the baseline's median exceeds tau, with
    its 95% band; (b) the IQM of the speed-up with its stratified bootstrap 95% interval; (c) P(fewer episodes
    than the baseline). Converged/runs on every row; legends outside the curves."""
    labels = [r["label"] for r in result.rows]
    colours = palette(labels)
    with style():
        fig, (ax_a, ax_b, ax_c) = figure(15.5, max(4.2, 0.45 * len(labels) + 2.8), 1, 3)
        for label in labels:
            prof, lo, hi = result.profiles[label]
            ax_a.plot(result.taus, prof, color=colours[label], linewidth=1.6, label=label)
            ax_a.fill_between(result.taus, lo, hi, color=colours[label], alpha=0.18, linewidth=0)
        if np.all(result.taus > 0):
            ax_a.set_xscale("log")
        ax_a.axvline(1.0, color="0.4", linestyle=":", linewidth=1)
        ax_a.set_xlabel("speed-up tau over the baseline's median (log)")
        ax_a.set_ylabel("fraction of runs with speed-up > tau")
        ax_a.set_title("(a) performance profiles", fontsize=10)
        ax_a.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
        pos = np.arange(len(labels))
        for ax, key, what in ((ax_b, "iqm", "(b) IQM of the speed-up, 95% CI"),
                              (ax_c, "p_improvement", f"(c) P(fewer episodes than {result.baseline})")):
            for i, r in enumerate(result.rows):
                mid = r[key]
                if not np.isfinite(mid):
                    ax.text(0.02, i, "baseline" if r["label"] == result.baseline else "–", va="center",
                            transform=ax.get_yaxis_transform(), fontsize=8)
                    continue
                if key == "iqm":
                    lo, hi = r["iqm_ci_lo"], r["iqm_ci_hi"]
                    ax.errorbar([mid], [i], xerr=[[max(mid - lo, 0)], [max(hi - mid, 0)]], fmt="o", capsize=4,
                                color=colours[r["label"]])
                else:
                    ax.barh([i], [mid], 0.55, color=colours[r["label"]])
                ax.annotate(f"{mid:.2f}", (mid, i), xytext=(0, 7), textcoords="offset points", ha="center",
                            fontsize=7.5)
            ax.set_yticks(pos, [f"{r['label']}\n{r['runs'] - r['censored']}/{r['runs']} converged, "
                                f"{r['problems']} problems" for r in result.rows], fontsize=7.5)
            ax.set_ylim(len(labels) - 0.5, -0.7)
            ax.axvline(1.0 if key == "iqm" else 0.5, color="0.4", linestyle=":", linewidth=1)
            ax.set_title(what, fontsize=10)
        ax_c.set_xlim(-0.02, 1.02)
        ax_b.set_xlabel("interquartile mean (1 = the baseline's median)")
        ax_c.set_xlabel("probability of improvement")
        fig.suptitle(title, fontsize=11)
    return fig


CLASS_MARKERS = {"none": "o", "geometry": "s", "oracle": "^"}
"""The marker of each information class in the Pareto figure (a class not listed: a diamond)."""


def drawable(points: pd.DataFrame) -> pd.DataFrame:
    """The points a Pareto figure can place on log-log axes: positive mean episodes (some run converged) and updates."""
    drawn = points.dropna(subset=["episodes", "updates"])
    return drawn[(drawn["episodes"] > 0) & (drawn["updates"] > 0)]


def pareto_figure(points: pd.DataFrame, fronts: Mapping[str, Sequence[str]], title: str) -> Any:
    """Mean episodes to convergence against mean Q updates (log-log), one point per variant (`points`: columns
    label, information, control, episodes, updates, converged, runs), marker and colour by information class,
    controls hollow; each class's Pareto front (`fronts`: class -> labels by increasing updates) joined by a dashed
    line of its colour."""
    drawn = drawable(points)
    classes = sorted(set(drawn["information"].astype(str)))
    colours = palette(classes)
    with style():
        fig, ax = figure(7.6, 5.6)
        for cls in classes:
            for control in (False, True):
                mine = drawn[(drawn["information"].astype(str) == cls) & (drawn["control"].astype(bool) == control)]
                if mine.empty:
                    continue
                ax.scatter(mine["updates"], mine["episodes"], s=64, marker=CLASS_MARKERS.get(cls, "D"),
                           facecolors="none" if control else colours[cls], edgecolors=colours[cls], linewidths=1.5,
                           label=f"{cls or 'unknown'}{' (control)' if control else ''}", zorder=3)
        for r in drawn.itertuples():
            ax.annotate(f"{r.label} ({r.converged}/{r.runs})", (r.updates, r.episodes), xytext=(5, 4),
                        textcoords="offset points", fontsize=7.5)
        for cls, front in fronts.items():
            on_front = drawn.set_index("label").reindex([f for f in front if f in set(drawn["label"])])
            if len(on_front) > 1:
                ax.plot(on_front["updates"], on_front["episodes"], linestyle="--", linewidth=1,
                        color=colours.get(cls, "0.35"), label=f"Pareto front: {cls or 'unknown'}", zorder=2)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("mean Q updates per run, real and planning (log)")
        ax.set_ylabel("mean episodes to convergence, converged runs (log)")
        ax.set_title(title, fontsize=10)
        ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3, frameon=False,
                  title="information class", title_fontsize=8)
    return fig
