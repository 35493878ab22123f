"""The cost axes: every comparison table shows environment steps, all Q updates and train seconds; the Pareto
figure per map family (drawn artists, log-log, classes marked, controls hollow); the front and the best method on
each axis, within each information class."""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from qpp.report import build_report, figures  # noqa: E402
from qpp.report.compare.pareto import best_text, cost_points, pareto_front  # noqa: E402
from test_report import md_tables, section, synthetic  # noqa: E402


def _points() -> pd.DataFrame:
    """Three methods of two classes and a control: a (none) 10 episodes at 1e5 updates, b (none) 100 at 1e3,
    c (none) 120 at 1e4 (beaten by b on both), g (oracle) 15 at 4e5, m (oracle control) 30 at 5e3."""
    return pd.DataFrame({"label": ["a", "b", "c", "g", "m"], "information": ["none", "none", "none", "oracle", "oracle"],
                         "control": [False, False, False, False, True], "runs": [5] * 5, "converged": [5, 5, 4, 5, 5],
                         "episodes": [10.0, 100.0, 120.0, 15.0, 30.0], "env_steps": [2e3, 3e4, 4e4, 1e3, 900.0],
                         "updates": [1e5, 1e3, 1e4, 4e5, 5e3], "train_seconds": [0.2, 0.1, 0.3, 0.5, 0.01]})


def test_pareto_front_keeps_the_methods_no_other_of_their_class_beats_and_never_a_control():
    """c is beaten by b on both episodes and updates; g (oracle) is beaten by a (none) but fronts are per class;
    the control m beats b but is not a method."""
    assert pareto_front(_points()) == {"none": ["b", "a"], "oracle": ["g"]}


def test_best_on_each_axis_is_named_within_each_information_class():
    """Per axis the lowest mean of each class: none's a on episodes, b on updates; oracle's g everywhere (the
    control m, lower on every axis, is left out)."""
    text = best_text(_points())
    assert "fewest episodes: none: a (10.0), oracle: g (15.0)" in text
    assert "fewest Q updates: none: b (1000), oracle: g (400000)" in text
    assert "fewest environment steps: none: a (2000), oracle: g (1000)" in text
    assert "m (" not in text


def test_cost_points_are_means_over_runs_with_episodes_over_converged_runs_only():
    """Episodes average the converged runs (10, 20); updates add planning to q_updates over every run."""
    runs = synthetic("mine", {"q": [10, 20, None]}, q_updates=lambda p, s: 100.0 * (s + 1),
                     planning_updates=lambda p, s: 1000.0)
    runs["label"] = "q"
    runs["outcome"] = np.where(runs["metrics.converged"] == 1, "converged", "censored")
    runs["episodes"] = runs["metrics.episodes_to_convergence"]
    row = cost_points(runs, {"q": "none"}).iloc[0]
    assert row["episodes"] == 15.0 and row["converged"] == 2 and row["runs"] == 3
    assert row["updates"] == 1000.0 + 200.0


def test_pareto_figure_draws_log_log_points_by_class_with_hollow_controls_and_the_front():
    """One scatter per (class, control) at (updates, episodes); log axes; the control's faces are empty; the
    dashed front of the class none passes through b then a (oracle's front of one point draws no line)."""
    points = _points()
    fig = figures.pareto_figure(points, {"none": ["b", "a"], "oracle": ["g"]}, "t")
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    by_label = {c.get_label(): c for c in ax.collections}
    assert set(by_label) == {"none", "oracle", "oracle (control)"}
    assert np.allclose(by_label["none"].get_offsets(), [[1e5, 10.0], [1e3, 100.0], [1e4, 120.0]])
    assert by_label["none"].get_paths() != by_label["oracle"].get_paths()  # another marker per class
    assert len(by_label["oracle (control)"].get_facecolors()) == 0 or \
        by_label["oracle (control)"].get_facecolors()[0][3] == 0  # hollow
    (front,) = [line for line in ax.lines if line.get_label().startswith("Pareto front")]  # one point: no line
    assert front.get_label() == "Pareto front: none"
    assert list(front.get_xdata()) == [1e3, 1e5] and list(front.get_ydata()) == [100.0, 10.0]
    assert sorted(t.get_text() for t in ax.texts)[0] == "a (5/5)"


def test_the_default_comparison_shows_the_cost_axes_and_a_pareto_figure_per_map_family(tmp_path):
    """An experiment no declaration names: its table has env steps, all Q updates and train s; one Pareto
    figure per map (family) and the text naming the best on each axis."""
    a = synthetic("mine", {"q": [10, 12, 14], "dynaq_classic": [3, 4, 5]},
                  q_updates=lambda p, s: 100.0, planning_updates=lambda p, s: 5000.0 if p == "dynaq_classic" else 0.0)
    b = a.copy()
    b["tags.qpp.map"] = "env2"
    b["run_id"] += "-env2"
    report = build_report(pd.concat([a, b], ignore_index=True), tmp_path / "out", bootstrap=100, comparisons=[])
    text = report.path.read_text()
    part = section(text, "## Experiment mine")
    table = md_tables(part)[0]
    row = next(r for r in table if r["variant"] == "dynaq\\_classic" or r["variant"].startswith("dynaq_classic"))
    assert row["mean Q updates (incl. planning)"] == "5100" and row["mean env steps"] == "1000"
    assert row["mean train s"] == "0.500"
    names = {p.name for p in report.figures}
    assert {"mine_pareto_env1.png", "mine_pareto_env2.png"} <= names
    assert "**Cost axes, env1**" in part and "fewest Q updates: q (100)" in part


def test_a_map_family_where_no_method_converged_gets_no_pareto_figure(tmp_path):
    """On env2 no run converged: no Pareto figure is drawn for it (an empty one, warning of no legend, was), and the
    text says why; env1's figure is still drawn."""
    import warnings

    a = synthetic("mine", {"q": [10, 12], "dynaq_classic": [3, 4]})
    b = synthetic("mine", {"q": [None, None], "dynaq_classic": [None, None]})
    b["tags.qpp.map"] = "env2"
    b["run_id"] += "-env2"
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message="No artists with labels")
        report = build_report(pd.concat([a, b], ignore_index=True), tmp_path / "out", bootstrap=100, comparisons=[])
    names = {p.name for p in report.figures}
    assert "mine_pareto_env1.png" in names and "mine_pareto_env2.png" not in names
    part = section(report.path.read_text(), "## Experiment mine")
    assert "**Cost axes, env2**" in part and "No method converged: no front, and no figure." in part
    assert "mine_pareto_env2.png" not in part


def test_tuning_trials_get_a_section_of_their_own_not_a_comparison(tmp_path):
    """An experiment of tuning trials (tag qpp.tune.protocol; metric objective, and `converged` a count of seeds) is
    not compared as training runs (it got a default comparison reading 0 converged, and a headline line): the
    section "Tuning studies" gives its trials, trial 0's objective and the best one; the training experiment beside
    it keeps its comparison."""
    trials = synthetic("tune_q", {"q": [None] * 4})
    trials["tags.qpp.tune.protocol"] = "abc123"
    trials["metrics.objective"] = [245.2, 180.0, 96.5, 300.0]
    trials["metrics.converged"] = 5.0
    trials["tags.mlflow.runName"] = [f"q-trial{i:02d}" for i in range(4)]
    runs = pd.concat([synthetic("mine", {"q": [10, 12]}), trials], ignore_index=True)
    report = build_report(runs, tmp_path / "out", bootstrap=100, comparisons=[])
    text = report.path.read_text()
    assert "## Experiment tune" not in text and "tune\\_q: no variant" not in text
    assert "## Experiment mine" in text
    row = md_tables(section(text, "## Tuning studies"))[0][0]
    assert row["study"] == "tune_q" and row["trials"] == "4"
    assert row["objective, the preset's own values"] == "245.20" and row["best objective"] == "96.50"
    assert row["tuned preset"] == "conf/algorithm/tuned_q.yaml"
