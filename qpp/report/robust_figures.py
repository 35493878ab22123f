"""Figures of the robustness sections (`qpp.report.robust`): Table 4's ratio over the env2 family, and the
switch effects on two maps. Same conventions as `qpp.report.figures` (own Agg canvas, seaborn style)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from qpp.report.figures import _figure, style

__all__ = ["effects", "ratio_family"]


def ratio_family(frame: pd.DataFrame, paper_ratio: float, title: str) -> Any:
    """One point per perturbation (ratio of means, 95% CI bar), coloured by whether it blocks env1's route."""
    import seaborn as sns

    with style():
        fig, ax = _figure(7.5, 3.6)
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
        ax.legend(fontsize=7, loc="best")
    return fig


def effects(frame: pd.DataFrame, title: str) -> Any:
    """Each switch's effect (Δ mean episodes, 95% CI) per map and criterion, one panel per ablation kind."""
    import seaborn as sns

    kinds = list(dict.fromkeys(frame["ablation"]))
    with style():
        fig, axes = _figure(6.0 * len(kinds), 0.35 * max(frame.groupby("ablation").size().max(), 4) + 1.6, 1, len(kinds))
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
            ax.legend(fontsize=7, loc="best")
        fig.suptitle(title)
    return fig
