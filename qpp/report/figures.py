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


def _nudged(values: Sequence[float], span: float, gap: float = 0.045) -> list[float]:
    """Label heights for `values` (in axis units of `span`): kept apart by at least `gap` of the span, in order."""
    order = np.argsort(values)
    out = [float(v) for v in values]
    for a, b in zip(order, order[1:]):
        if out[b] - out[a] < gap * span:
            mid = (out[a] + out[b]) / 2
            out[a], out[b] = mid - gap * span / 2, mid + gap * span / 2
    return out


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
    done = data[data["outcome"] == "converged"]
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
        labels.append(f"{p}\n{values[p].size}/{n} converged" + (f", {caps[p].size} censored" if caps[p].size else ""))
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


MIN_RUNS = 5
"""Steps-per-episode curves end where fewer runs than this are still training (their mean says little)."""


def steps_curve(ax: Any, curves: Mapping[str, Mapping[str, pd.Series]], representative: Mapping[str, str] | None,
                order: Sequence[str], title: str, min_runs: int = MIN_RUNS) -> Any:
    """Steps per episode against episode: per preset the mean over the runs still training with a 95% band,
    cut where fewer than `min_runs` remain, and on a second axis how many runs are still training.

    `curves[preset][run_id]` is a run's series. Runs stop at convergence, so the mean at episode e is over the
    runs still training at e. `representative` is not drawn (kept for callers).
    """
    colours = palette(order)
    drawn = False
    counts = ax.twinx()
    counts.grid(False)
    for preset in order:
        runs = curves.get(preset) or {}
        if not runs:
            continue
        band = _band(runs)
        need = min(min_runs, len(runs))
        keep = band["n"] >= need
        last = int(band.index[keep][-1]) if keep.any() else None
        part = band[keep]
        x = part.index.to_numpy()
        cut = (f", cut after episode {last} (then fewer than {need} runs)"
               if last is not None and last < int(band.index[-1]) else "")
        ax.plot(x, part["mean"], color=colours[preset], linewidth=1.6,
                label=f"{preset}: mean of the runs still training, 95% band{cut}")
        ax.fill_between(x, part["lo"], part["hi"], color=colours[preset], alpha=0.25, linewidth=0)
        counts.step(band.index, band["n"], where="post", color=colours[preset], linewidth=1.0, alpha=0.55,
                    linestyle=(0, (1, 1)), label=f"{preset}: runs still training (of {len(runs)})")
        drawn = True
    if drawn:
        ax.set_yscale("log")
        lines = ax.get_legend_handles_labels()
        more = counts.get_legend_handles_labels()
        ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=7, loc="upper right", framealpha=0.85)
        from matplotlib.ticker import MaxNLocator

        counts.set_ylim(0, None)
        counts.yaxis.set_major_locator(MaxNLocator(integer=True))
        counts.set_ylabel("runs still training (dotted)")
    else:
        counts.set_visible(False)
        ax.text(0.5, 0.5, "no steps series logged", ha="center", va="center", transform=ax.transAxes)
    ax.set_zorder(counts.get_zorder() + 1)  # the means above the counts
    ax.patch.set_visible(False)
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
        fig, axes = _panel_grid(len(quantities), 2, 6.2, 4.4)
        for ax, (col, label) in zip(axes, quantities):
            data = points[np.isfinite(points[col]) & (points[col] > 0)]
            if not data.empty:
                sns.scatterplot(data=data, x="free_cells", y=col, hue="preset", hue_order=presets, palette=colours,
                                ax=ax, s=22, legend=False, alpha=0.8)
            out = censored[np.isfinite(censored[col]) & (censored[col] > 0)]
            for preset in presets:
                part = out[out["preset"] == preset]
                if len(part):
                    ax.scatter(part["free_cells"], part[col], s=30, facecolors="none", edgecolors=[colours[preset]],
                               linewidths=1.3, zorder=4)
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
            if len(out):
                handles.append(Line2D([], [], color="0.35", marker="o", markerfacecolor="none", linestyle="",
                                      label=f"hollow: censored at its cap ({len(out)} runs, not fitted)"))
            ax.set_title(f"{label} against free cells (n={len(data)} converged, {len(out)} censored runs)",
                         fontsize=10)
            ax.legend(handles=handles, fontsize=7.5, framealpha=0.85)
        fig.suptitle("Scaling on random maps: converged runs (filled) with least-squares fits on log-log axes; "
                     "censored runs (hollow) at their cap", fontsize=11)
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
            ax.set_yscale("log")
            ax.set_xlabel("episode")
            ax.set_ylabel("share-set length (states over all chains, log)")
            ax.set_title(f"{preset} (n={n} runs)", fontsize=10)
            ax.legend(fontsize=7.5, framealpha=0.85)
        fig.suptitle("Share-set growth per episode on random maps (mean, 95% band over runs still training)",
                     fontsize=11)
    return fig
