"""The ablation figures: episodes per ladder rung and leave-one-out member with their intervals, and each
switch's effect per map and criterion."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from qpp.report.figures.base import figure, style

__all__ = ["ablation", "effects"]


def _interval_panel(ax: Any, rows: pd.DataFrame, horizontal: bool, title: str, colour: Any) -> None:
    """Every converged run (dots), censored runs (crosses at their cap), the mean with its bootstrap interval."""
    labels = list(rows["label"])
    pos = np.arange(len(labels))
    gen = np.random.default_rng(0)
    for i, vals in enumerate(rows["values"]):
        vals = np.asarray(vals, dtype=float)
        if vals.size:
            jitter = i + gen.uniform(-0.12, 0.12, vals.size)
            xy = (vals, jitter) if horizontal else (jitter, vals)
            ax.scatter(*xy, s=12, color="0.55", zorder=3, linewidths=0)
    caps = rows["censored_at"] if "censored_at" in rows else [[] for _ in labels]
    any_censored = False
    for i, vals in enumerate(caps):
        vals = np.asarray(vals, dtype=float)
        if vals.size:
            any_censored = True
            jitter = i + gen.uniform(-0.12, 0.12, vals.size)
            xy = (vals, jitter) if horizontal else (jitter, vals)
            ax.scatter(*xy, s=30, marker="x", color="#d62728", zorder=4, linewidths=1.2)
    mean = rows["mean"].to_numpy(float)
    lo = mean - rows["ci_lo"].to_numpy(float)
    hi = rows["ci_hi"].to_numpy(float) - mean
    err = np.vstack([np.nan_to_num(lo, nan=0.0), np.nan_to_num(hi, nan=0.0)])
    what = "episodes to convergence\n(mean of converged runs, 95% bootstrap CI)"
    if horizontal:
        ax.errorbar(mean, pos, xerr=err, fmt="o", color=colour, capsize=4, markersize=6, zorder=5)
        ax.set_yticks(pos, [f"{lab}  ({cnt})" for lab, cnt in zip(labels, rows["count"])])
        ax.set_ylim(len(labels) - 0.5, -0.5)
        ax.set_xlabel(what)
        ax.set_ylabel("")
    else:
        ax.errorbar(pos, mean, yerr=err, fmt="o", color=colour, capsize=4, markersize=6, zorder=5)
        ax.set_xticks(pos, [f"{lab}\n({cnt})" for lab, cnt in zip(labels, rows["count"])], fontsize=7.5)
        ax.set_xlim(-0.5, len(labels) - 0.5)
        ax.set_ylabel(what)
        ax.set_xlabel("")
    everything = np.concatenate([np.asarray(v, dtype=float) for v in list(rows["values"]) + list(caps)] or [[]])
    everything = everything[np.isfinite(everything) & (everything > 0)]
    if everything.size and everything.max() / everything.min() > 20:  # spans decades: a log axis shows them all
        (ax.set_xscale if horizontal else ax.set_yscale)("log")
        what += " (log)"
        (ax.set_xlabel if horizontal else ax.set_ylabel)(what)
    if any_censored:
        from matplotlib.lines import Line2D

        ax.legend(handles=[Line2D([], [], color="0.55", marker="o", linestyle="", label="converged run"),
                           Line2D([], [], color="#d62728", marker="x", linestyle="", label="censored run (at its cap)"),
                           Line2D([], [], color=colour, marker="o", label="mean, 95% CI")],
                  fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.14 if horizontal else -0.2), ncol=3,
                  frameon=False)
    ax.set_title(title, fontsize=10)


def ablation(ladder: pd.DataFrame | None, loo: pd.DataFrame | None) -> Any:
    """The ablation chart: episodes per ladder rung (a) and per leave-one-out member (b), with intervals.

    Each frame has columns label, values (the converged runs' episodes), mean, ci_lo, ci_hi, count
    ("converged/total").
    """
    import seaborn as sns

    panels = [(k, f) for k, f in (("ladder", ladder), ("loo", loo)) if f is not None and len(f)]
    with style():
        colours = sns.color_palette("colorblind", 2)
        longest = max(len(f) for _, f in panels)
        fig, axes = figure(7.0 * len(panels), max(4.0, min(6.5, 2.5 + 0.35 * longest)), 1, len(panels))
        axes = np.atleast_1d(axes)
        for i, (ax, (kind, frame)) in enumerate(zip(axes, panels)):
            n = sum(len(v) for v in frame["values"])
            if kind == "ladder":
                _interval_panel(ax, frame, False, f"(a) ladder: one switch added per rung ({n} converged runs)",
                                colours[0])
            else:
                _interval_panel(ax, frame, True, f"(b) leave-one-out from dyna_sspfq ({n} converged runs)",
                                colours[1])
        fig.suptitle("Ablation (env1): episodes to convergence per member; (converged/total) under each label",
                     fontsize=11)
    return fig


def effects(frame: pd.DataFrame, title: str) -> Any:
    """Each switch's effect (Δ mean episodes, 95% CI) per map and criterion, one panel per ablation kind."""
    import seaborn as sns

    kinds = list(dict.fromkeys(frame["ablation"]))
    with style():
        fig, axes = figure(6.0 * len(kinds), 0.35 * max(frame.groupby("ablation").size().max(), 4) + 1.6, 1, len(kinds))
        axes = np.atleast_1d(axes).ravel()
        groups = list(dict.fromkeys(frame["map"] + " / " + frame["criterion"]))
        colours = dict(zip(groups, sns.color_palette("colorblind", max(len(groups), 1))))
        for ax, kind in zip(axes, kinds):
            part = frame[frame["ablation"] == kind]
            members = list(dict.fromkeys(part["label"]))
            step = 0.8 / max(len(groups), 1)
            for j, g in enumerate(groups):
                sub = part[(part["map"] + " / " + part["criterion"]) == g]
                y = np.array([members.index(m) for m in sub["label"]]) + (j - (len(groups) - 1) / 2) * step
                x = sub["effect"].to_numpy(float)
                lo = np.maximum(x - sub["ci_lo"].to_numpy(float), 0)
                hi = np.maximum(sub["ci_hi"].to_numpy(float) - x, 0)
                ax.errorbar(x, y, xerr=[np.nan_to_num(lo), np.nan_to_num(hi)], fmt="o", ms=3, lw=1, capsize=2,
                            color=colours[g], label=g)
            ax.axvline(0, color="0.4", lw=1)
            ax.set_yticks(range(len(members)))
            ax.set_yticklabels(members, fontsize=8)
            ax.invert_yaxis()
            ax.set_xscale("symlog", linthresh=10)
            ax.set_xlabel("effect on episodes to convergence (Δ mean; symlog)")
            ax.set_title(kind)
            ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.06), ncol=2, frameon=False)
        fig.suptitle(title)
    return fig
