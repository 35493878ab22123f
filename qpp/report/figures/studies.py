"""The figures of the studies beyond the paper's tables: scaling on random maps, share-set growth, Table 4 over
a family of env2, and the map-aware presets per problem."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from qpp.report.figures.base import figure, mean_band, palette, panel_grid, style
from qpp.report.runs import OUTCOME_CONVERGED
from qpp.tracking import schema

__all__ = ["beyond_episodes", "ratio_family", "scaling", "share_set"]


def scaling(points: pd.DataFrame, fits: pd.DataFrame, quantities: Sequence[tuple[str, str]],
            censored: pd.DataFrame | None = None) -> Any:
    """Log-log panels of each quantity against free cells, per preset, with the fitted power laws.

    `points`: columns preset, free_cells and one per quantity (converged runs); `fits`: preset, quantity, slope,
    intercept. `censored` (same columns; episodes = the cap) is drawn as hollow markers: runs that stopped at
    their cap, outside the fits, so that a failure to scale shows in the figure.
    """
    import seaborn as sns

    censored = censored if censored is not None else points.iloc[0:0]
    presets = sorted(set(points["preset"]) | set(censored["preset"]))
    colours = palette(presets)
    with style():
        fig, axes = panel_grid(len(quantities), 2, 6.2, 5.2)
        for ax, (col, label) in zip(axes, quantities):
            data = points[np.isfinite(points[col]) & (points[col] > 0)]
            if not data.empty:
                sns.scatterplot(data=data, x=schema.FREE_CELLS, y=col, hue="preset", hue_order=presets, palette=colours,
                                ax=ax, s=22, legend=False, alpha=0.8)
            out = censored[np.isfinite(censored[col]) & (censored[col] > 0)]
            for preset in presets:
                part = out[out["preset"] == preset]
                if len(part):
                    ax.scatter(part[schema.FREE_CELLS], part[col], s=30, facecolors="none",
                               edgecolors=[colours[preset]], linewidths=1.3, zorder=4)
            xs = np.geomspace(max(points[schema.FREE_CELLS].min(), 1), max(points[schema.FREE_CELLS].max(), 2), 50)
            handles = []
            from matplotlib.lines import Line2D

            for preset in presets:
                fit = fits[(fits["preset"] == preset) & (fits["quantity"] == col)]
                slope = float(fit["slope"].iloc[0]) if len(fit) else math.nan
                if math.isfinite(slope):
                    ax.plot(xs, 10 ** (float(fit["intercept"].iloc[0]) + slope * np.log10(xs)),
                            color=colours[preset], linewidth=1.2)
                handles.append(Line2D([], [], color=colours[preset], marker="o",
                                      label=f"{preset}: slope {slope:.2f}" if math.isfinite(slope) else
                                      f"{preset}: no fit"))
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("free cells (log)")
            ax.set_ylabel(f"{label} (log)")
            if len(out):
                handles.append(Line2D([], [], color="0.35", marker="o", markerfacecolor="none", linestyle="",
                                      label=f"hollow: censored at its cap ({len(out)} runs, not fitted)"))
            ax.set_title(f"{label} against free cells (n={len(data)} converged, {len(out)} censored runs)",
                         fontsize=10)
            ax.legend(handles=handles, fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2,
                      frameon=False)
        fig.suptitle("Scaling on random maps: converged runs (filled) with least-squares fits on log-log axes; "
                     "censored runs (hollow) at their cap", fontsize=11)
    return fig


def share_set(curves: Mapping[str, Mapping[int, Mapping[str, pd.Series]]]) -> Any:
    """Share-set growth: mean ``train/share_set_length`` per episode, one panel per chain preset, hue = size."""
    import seaborn as sns

    presets = list(curves)
    with style():
        fig, axes = panel_grid(len(presets), 3, 5.2, 4.8)
        for ax, preset in zip(axes, presets):
            sizes = sorted(curves[preset])
            colours = dict(zip(sizes, sns.color_palette("viridis", max(len(sizes), 1))))
            n = 0
            for size in sizes:
                runs = curves[preset][size]
                n += len(runs)
                band = mean_band(runs)
                ax.plot(band.index, band["mean"], color=colours[size], label=f"{size} x {size} ({len(runs)} runs)")
                ax.fill_between(band.index, band["lo"], band["hi"], color=colours[size], alpha=0.2, linewidth=0)
            ax.set_yscale("log")
            ax.set_xlabel(schema.EPISODE)
            ax.set_ylabel("share-set length (states over all chains, log)")
            ax.set_title(f"{preset} (n={n} runs)", fontsize=10)
            ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2, frameon=False)
        fig.suptitle("Share-set growth per episode on random maps (mean, 95% band over runs still training)",
                     fontsize=11)
    return fig


def ratio_family(frame: pd.DataFrame, paper_ratio: float, title: str) -> Any:
    """One point per perturbation (ratio of means, 95% CI bar), coloured by whether it blocks env1's route."""
    import seaborn as sns

    with style():
        fig, ax = figure(7.5, 3.6)
        order = frame.sort_values("ratio").reset_index(drop=True)
        kinds = sorted(order["blocks"].astype(str).unique())
        colours = dict(zip(kinds, sns.color_palette("colorblind", max(len(kinds), 1))))
        for i, row in order.iterrows():
            c = colours[str(row["blocks"])]
            ax.errorbar(i, row["ratio"], yerr=[[max(row["ratio"] - row["ci_lo"], 0)], [max(row["ci_hi"] - row["ratio"], 0)]],
                        fmt="o", color=c, capsize=2, lw=1)
        for kind, c in colours.items():
            ax.plot([], [], "o", color=c, label=kind)
        ax.axhline(paper_ratio, ls="--", color="0.3", lw=1, label=f"paper {paper_ratio:.2f}x")
        ax.axhline(1.0, ls=":", color="0.6", lw=1)
        ax.set_yscale("log")
        ax.set_xticks(range(len(order)))
        ax.set_xticklabels([str(int(k)) for k in order["perturbation"]], fontsize=7)
        ax.set_xlabel("perturbation seed K (sorted by ratio)")
        ax.set_ylabel("episodes ratio dyna_q / q (log)")
        ax.set_title(title)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    return fig


def beyond_episodes(points: pd.DataFrame, order: list[str], hatched: Sequence[str] = (),
                    title: str = "Beyond the paper: episodes to convergence per map and preset (log scale)") -> Any:
    """One panel per problem (wrapping at 3 columns): per preset a bar of the median episodes to convergence of its
    converged runs (log scale), "k/N" (converged of its runs) on every bar, and "0/N" where none converged; the
    presets in `hatched` (the map-aware ones) hatched. `points`: columns problem, preset, episodes, outcome (every
    run)."""
    with style():
        problems = list(dict.fromkeys(points["problem"]))
        fig, axes = panel_grid(len(problems), 3, 5.2, 3.9)
        colours = palette(order)
        done = points[points["outcome"] == OUTCOME_CONVERGED]
        top = float(done["episodes"].max()) if len(done) else 10.0
        for ax, prob in zip(axes, problems):
            mine = points[points["problem"] == prob]
            x = np.arange(len(order))
            for i, p in enumerate(order):
                runs = mine[mine["preset"] == p]
                conv = runs[runs["outcome"] == OUTCOME_CONVERGED]["episodes"]
                if runs.empty:
                    continue
                if len(conv):
                    med = float(conv.median())
                    ax.bar(i, med, 0.75, color=colours[p], hatch="//" if p in hatched else None, edgecolor="white")
                    ax.annotate(f"{len(conv)}/{len(runs)}", (i, med), xytext=(0, 2), textcoords="offset points",
                                ha="center", va="bottom", fontsize=6.5)
                else:
                    ax.annotate(f"0/{len(runs)}", (i, 1.0), xytext=(0, 2), textcoords="offset points", ha="center",
                                va="bottom", fontsize=6.5, color="#b2182b", fontweight="bold")
            ax.set_yscale("log")
            ax.set_ylim(0.8, max(top, 10.0) * 3)
            ax.set_xticks(x, order, rotation=45, ha="right", fontsize=7)
            ax.set_title(f"{prob} (n={len(mine)} runs)", fontsize=9)
        for ax in axes[::3]:
            ax.set_ylabel("median episodes (converged runs)", fontsize=8)
        fig.suptitle(title + "; k/N on each bar: converged of its runs" + (
            "; hatched: map-aware presets" if hatched else ""), fontsize=10)
    return fig
