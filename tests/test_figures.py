"""The report's figures, checked on the drawn matplotlib artists: per-run panels as points
over boxes with our mean beside the paper's, steps curves cut below 5 runs with the runs still training on a
second axis, censored scaling runs as hollow markers, and a log share-set panel."""

from __future__ import annotations

import numpy as np
import pandas as pd

from qpp.report import figures


def _runs():
    rows = [{"preset": "q", "seed": s, "outcome": "converged", "episodes": e, "censor_at": np.nan}
            for s, e in enumerate((250, 270, 290))]
    rows += [{"preset": "sspfq", "seed": s, "outcome": "converged", "episodes": e, "censor_at": np.nan}
             for s, e in enumerate((80, 90))]
    rows.append({"preset": "sspfq", "seed": 2, "outcome": "censored", "episodes": np.nan, "censor_at": 500})
    return pd.DataFrame(rows)


def test_per_run_draws_points_per_seed_our_mean_beside_the_papers_and_no_lines_joining_seeds():
    fig, ax = figures.figure(6, 4)
    figures.per_run(ax, _runs(), ["q", "sspfq"], "t", paper_means={"q": 350.74, "sspfq": 88.0})
    texts = sorted(t.get_text() for t in ax.texts)
    assert texts == ["ours 270.0", "ours 85.0", "paper 350.7", "paper 88.0"]
    # no line through the runs: the only lines are the boxes' (whiskers, caps, medians), none with > 2 points
    assert all(len(line.get_xdata()) <= 2 for line in ax.lines)
    points = [c.get_offsets() for c in ax.collections]
    seeds = [p for p in points if len(p) in (2, 3)]
    assert sorted(len(p) for p in seeds) == [2, 3]  # one point per converged run
    assert any(np.allclose(p, [[p[0][0], 500.0]]) for p in points if len(p) == 1)  # the censored run at its cap
    means = {round(float(p[0][1]), 2) for p in points if len(p) == 1}
    assert {270.0, 85.0, 350.74, 88.0} <= means
    # our 85.0 and the paper's 88.0 are close: their labels are moved apart
    y = {t.get_text(): t.xy[1] for t in ax.texts}
    lo, hi = ax.get_ylim()
    assert abs(y["ours 85.0"] - y["paper 88.0"]) >= 0.045 * (hi - lo) - 1e-9
    assert y["paper 88.0"] > y["ours 85.0"]  # in their order


def test_nudged_keeps_labels_apart_in_order():
    from qpp.report.figures.paper import _nudged

    assert _nudged([10.0, 10.5, 50.0], 100.0) == [pytest_approx(8.0), pytest_approx(12.5), 50.0]


def pytest_approx(x):
    import pytest

    return pytest.approx(x, abs=1e-9)


def test_steps_curve_is_cut_below_five_runs_and_counts_the_runs_still_training():
    runs = {f"r{k}": pd.Series(np.full(10 * (k + 1), 100.0 + k), index=np.arange(1, 10 * (k + 1) + 1))
            for k in range(6)}  # runs of 10, 20, ..., 60 episodes
    fig, ax = figures.figure(6, 4)
    figures.steps_curve(ax, {"q": runs}, None, ["q"], "t")
    (mean,) = [line for line in ax.lines if line.get_label().startswith("q: mean")]
    assert mean.get_xdata().max() == 20  # 6 runs until 10, 5 until 20, then 4: cut
    assert "cut after episode 20 (then fewer than 5 runs)" in mean.get_label()
    assert not [line for line in ax.lines if line.get_linestyle() == "--"]  # no dashed median run
    (twin,) = [a for a in fig.axes if a is not ax and a.bbox.bounds == ax.bbox.bounds]
    (count,) = twin.lines
    assert count.get_ydata().max() == 6 and count.get_ydata().min() == 1
    labels = ax.get_legend().get_texts()
    assert any(t.get_text() == "q: runs not yet converged (of 6)" for t in labels)


def test_scaling_draws_censored_runs_hollow_at_their_cap_and_share_set_is_log():
    pts = pd.DataFrame({"preset": ["q", "q"], "size": [16, 32], "free_cells": [200.0, 800.0],
                        "episodes": [100.0, 200.0]})
    cens = pd.DataFrame({"preset": ["q"], "size": [64], "free_cells": [3200.0], "episodes": [2000.0]})
    fits = pd.DataFrame([{"preset": "q", "quantity": "episodes", "slope": 0.5, "intercept": 1.0}])
    fig = figures.scaling(pts, fits, [("episodes", "episodes")], censored=cens)
    ax = fig.axes[0]
    hollow = [c for c in ax.collections if len(c.get_facecolor()) == 0 or c.get_facecolor()[0][3] == 0]
    assert len(hollow) == 1 and np.allclose(hollow[0].get_offsets(), [[3200.0, 2000.0]])
    assert "1 censored" in ax.get_title()
    curves = {"ssq": {16: {"a": pd.Series([1.0, 10.0, 100.0])}}}
    assert figures.share_set(curves).axes[0].get_yscale() == "log"


def test_tick_labels_break_before_a_labels_bracket_not_inside_a_preset_name():
    """A variant label wraps before its ``[``; a preset name breaks at an underscore only when it is too long."""
    from qpp.report.figures.paper import _wrapped

    assert _wrapped("q_pathnum[alpha=0.25]") == "q_pathnum\n[alpha=0.25]"
    assert _wrapped("dyna_sspfq_geo") == "dyna_sspfq_geo"  # 14 characters: fits
    assert _wrapped("prioritized_sweeping") == "prioritized_\nsweeping"
    assert _wrapped("q") == "q"
