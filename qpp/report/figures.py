"""The report's figures (SPEC 6: Figures 1-5, plus the ablation and scaling charts), seaborn on Agg.

Each function returns a matplotlib Figure drawn on its own Agg canvas (`qpp.plots.new_figure`): no pyplot,
no change of the global backend, nothing at import. `save` writes a PNG at DPI. Styles are seaborn's,
applied inside the functions (`style`), so the caller's matplotlib settings are left alone.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["DPI", "ablation", "maps", "per_run", "save", "scaling", "share_set", "steps_curve", "style",
           "table_figure"]

DPI = 120


@contextlib.contextmanager
def style():
    """Seaborn's whitegrid style and notebook context, for the figures made inside the block."""
    import seaborn as sns

    with sns.axes_style("whitegrid"), sns.plotting_context("notebook", font_scale=0.85):
        yield


def _figure(width: float, height: float, nrows: int = 1, ncols: int = 1):
    from qpp.plots import new_figure

    return new_figure(width, height, nrows, ncols)


def _panel_grid(n: int, max_cols: int, panel_width: float, panel_height: float):
    """(Figure, flat array of n Axes) on a grid of at most `max_cols` columns; cells beyond n are hidden."""
    ncols = min(n, max_cols)
    nrows = math.ceil(n / ncols)
    fig, axes = _figure(panel_width * ncols, panel_height * nrows, nrows, ncols)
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


def per_run(ax: Any, runs: pd.DataFrame, order: Sequence[str], title: str,
            paper_means: Mapping[str, float] | None = None, value: str = "episodes") -> Any:
    """Episodes to convergence of every run (x: seed) per preset; censored runs as crosses at their cap.

    `runs` has columns preset, seed, outcome and `value`; `paper_means` draws the paper's mean per preset as
    a dashed line.
    """
    import seaborn as sns

    colours = palette(order)
    data = runs[runs["preset"].isin(order)].copy()
    data["run"] = pd.to_numeric(data["seed"], errors="coerce")
    if data["run"].isna().any():
        data["run"] = data.groupby("preset").cumcount()
    done = data[data["outcome"] == "converged"].sort_values("run")
    for preset in order:
        part = done[done["preset"] == preset]
        if len(part) > 1:
            ax.plot(part["run"], part[value], color=colours[preset], linewidth=0.8, alpha=0.6)
    if not done.empty:
        sns.scatterplot(data=done, x="run", y=value, hue="preset", hue_order=list(order), palette=colours,
                        s=28, ax=ax, legend=False, edgecolor="none")
    cens = data[data["outcome"] == "censored"]
    caps = sorted(set(pd.to_numeric(cens["censor_at"], errors="coerce").dropna().tolist()))
    for preset in order:
        part = cens[cens["preset"] == preset]
        if len(part):
            ax.scatter(part["run"], pd.to_numeric(part["censor_at"], errors="coerce"), marker="x", s=40,
                       color=colours[preset], linewidths=1.5, zorder=5)
    for cap in caps:
        ax.axhline(cap, color="0.4", linestyle=":", linewidth=1)
    from matplotlib.lines import Line2D

    handles = []
    for preset in order:
        k = int((done["preset"] == preset).sum())
        c = int((cens["preset"] == preset).sum())
        n = int((data["preset"] == preset).sum())
        label = f"{preset} (n={n}; {k} converged" + (f", {c} censored ×" if c else "") + ")"
        handles.append(Line2D([], [], color=colours[preset], marker="o", linewidth=0.8, label=label))
        if paper_means and preset in paper_means:
            ax.axhline(paper_means[preset], color=colours[preset], linestyle="--", linewidth=1, alpha=0.8)
    if paper_means:
        handles.append(Line2D([], [], color="0.3", linestyle="--", label="paper's mean"))
    if caps:
        handles.append(Line2D([], [], color="0.4", linestyle=":", marker="x",
                              label="censored at " + ", ".join(f"{int(c)}" for c in caps) + " (episodes run)"))
    ax.legend(handles=handles, fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2,
              frameon=False)
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("run (seed)")
    ax.set_ylabel("episodes to convergence")
    ax.set_title(title, fontsize=10)
    return ax


def _band(series: Mapping[str, pd.Series]) -> pd.DataFrame:
    """Per episode: mean, 95% normal interval of the mean, and n over the runs still training."""
    matrix = pd.concat(list(series.values()), axis=1)
    n = matrix.notna().sum(axis=1)
    mean = matrix.mean(axis=1)
    se = matrix.std(axis=1, ddof=1) / np.sqrt(n)
    half = 1.96 * se.where(n >= 2)
    floor = float(matrix.min().min()) if matrix.notna().any().any() else 0.0
    lo = (mean - half).clip(lower=floor) if floor > 0 else mean - half  # a log axis cannot show <= 0
    return pd.DataFrame({"mean": mean, "lo": lo, "hi": mean + half, "n": n})


def steps_curve(ax: Any, curves: Mapping[str, Mapping[str, pd.Series]], representative: Mapping[str, str],
                order: Sequence[str], title: str) -> Any:
    """Steps per episode against episode: per preset the mean over runs with a 95% band, and one run.

    `curves[preset][run_id]` is a run's series; `representative[preset]` the run drawn thin and dashed (the
    median run). Runs stop at convergence, so the mean at episode e is over the runs still training at e.
    """
    colours = palette(order)
    drawn = False
    for preset in order:
        runs = curves.get(preset) or {}
        if not runs:
            continue
        band = _band(runs)
        x = band.index.to_numpy()
        ax.plot(x, band["mean"], color=colours[preset], linewidth=1.6,
                label=f"{preset}: mean of {len(runs)} runs, 95% band")
        ax.fill_between(x, band["lo"], band["hi"], color=colours[preset], alpha=0.25, linewidth=0)
        rep = representative.get(preset)
        if rep in runs:
            s = runs[rep]
            ax.plot(s.index, s.values, color=colours[preset], linewidth=0.7, linestyle="--", alpha=0.9,
                    label=f"{preset}: median run")
        drawn = True
    if drawn:
        ax.set_yscale("log")
        ax.legend(fontsize=7.5, loc="upper right", framealpha=0.85)
    else:
        ax.text(0.5, 0.5, "no steps series logged", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("episode")
    ax.set_ylabel("steps in the episode (log)")
    ax.set_title(title, fontsize=10)
    return ax


def table_figure(runs: pd.DataFrame, order: Sequence[str], title_a: str, paper_means: Mapping[str, float],
                 curves: Mapping[str, Mapping[str, pd.Series]] | None = None,
                 representative: Mapping[str, str] | None = None, title_b: str = "", suptitle: str = "") -> Any:
    """Figure 2 (one panel: per-run episodes) or Figures 3-5 ((a) per-run episodes, (b) steps per episode)."""
    with style():
        if curves is None:
            fig, ax = _figure(8.0, 4.6)
            per_run(ax, runs, order, title_a, paper_means)
        else:
            fig, (ax_a, ax_b) = _figure(13.0, 4.8, 1, 2)
            per_run(ax_a, runs, order, "(a) " + title_a, paper_means)
            steps_curve(ax_b, curves, representative or {}, order, "(b) " + title_b)
        if suptitle:
            fig.suptitle(suptitle, fontsize=11)
    return fig


def maps(panels: Sequence[tuple[Any, Mapping[str, Sequence[tuple[int, int]] | None], str]], suptitle: str) -> Any:
    """Figure 1: each panel (grid, {label: path}, title) drawn with `qpp.plots.draw_grid`."""
    from qpp.plots import draw_grid

    with style():
        fig, axes = _figure(5.6 * len(panels), 6.4, 1, len(panels))
        axes = np.atleast_1d(axes)
        for ax, (grid, paths, title) in zip(axes, panels):
            ax.grid(False)
            draw_grid(ax, grid, paths, title=title)
        fig.suptitle(suptitle, fontsize=11)
    return fig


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
                  fontsize=7.5, framealpha=0.85)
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
        fig, axes = _figure(7.0 * len(panels), max(4.0, min(6.5, 2.5 + 0.35 * longest)), 1, len(panels))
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


def scaling(points: pd.DataFrame, fits: pd.DataFrame, quantities: Sequence[tuple[str, str]]) -> Any:
    """Log-log panels of each quantity against free cells, per preset, with the fitted power laws.

    `points`: columns preset, free_cells and one per quantity; `fits`: preset, quantity, slope, intercept.
    """
    import seaborn as sns

    presets = sorted(points["preset"].unique())
    colours = palette(presets)
    with style():
        fig, axes = _panel_grid(len(quantities), 2, 6.2, 4.4)
        for ax, (col, label) in zip(axes, quantities):
            data = points[np.isfinite(points[col]) & (points[col] > 0)]
            if not data.empty:
                sns.scatterplot(data=data, x="free_cells", y=col, hue="preset", hue_order=presets, palette=colours,
                                ax=ax, s=22, legend=False, alpha=0.8)
            xs = np.geomspace(max(points["free_cells"].min(), 1), max(points["free_cells"].max(), 2), 50)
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
            ax.set_title(f"{label} against free cells (n={len(data)} runs)", fontsize=10)
            ax.legend(handles=handles, fontsize=7.5, framealpha=0.85)
        fig.suptitle("Scaling on random maps: converged runs, least-squares fits on log-log axes", fontsize=11)
    return fig


def share_set(curves: Mapping[str, Mapping[int, Mapping[str, pd.Series]]]) -> Any:
    """Share-set growth: mean ``train/share_set_length`` per episode, one panel per chain preset, hue = size."""
    import seaborn as sns

    presets = list(curves)
    with style():
        fig, axes = _panel_grid(len(presets), 3, 5.2, 4.2)
        for ax, preset in zip(axes, presets):
            sizes = sorted(curves[preset])
            colours = dict(zip(sizes, sns.color_palette("viridis", max(len(sizes), 1))))
            n = 0
            for size in sizes:
                runs = curves[preset][size]
                n += len(runs)
                band = _band(runs)
                ax.plot(band.index, band["mean"], color=colours[size], label=f"{size} x {size} ({len(runs)} runs)")
                ax.fill_between(band.index, band["lo"], band["hi"], color=colours[size], alpha=0.2, linewidth=0)
            ax.set_xlabel("episode")
            ax.set_ylabel("share-set length (states over all chains)")
            ax.set_title(f"{preset} (n={n} runs)", fontsize=10)
            ax.legend(fontsize=7.5, framealpha=0.85)
        fig.suptitle("Share-set growth per episode on random maps (mean, 95% band over runs still training)",
                     fontsize=11)
    return fig
