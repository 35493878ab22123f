"""Methods ranked within each information class, never across; controls shown, not ranked: the ranking by hand,
in the default comparison when classes are mixed, and in "Beyond the paper"."""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import math  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from qpp.report import build_report, stats  # noqa: E402
from qpp.report.compare.ranking import Ranked, censored_median, rank_within_classes  # noqa: E402
from qpp.report.summary import VariantStats  # noqa: E402
from test_report import md_tables, section, synthetic  # noqa: E402


def _v(values: list[float], censored: int = 0) -> VariantStats:
    summary = stats.summarize(np.array(values, float), censored, 0, 10, np.random.default_rng(0))
    nan = (math.nan, 0)
    return VariantStats("p", pd.DataFrame(), summary, np.array(values, float), [], (0, 0), nan, nan, nan, nan, nan, [])


def test_a_censored_run_counts_above_every_converged_one_in_the_median():
    """Runs 10, 20 and two censored: the median is the mean of 20 and a censored run, infinite; 10, 20, 30 and
    one censored: 25."""
    assert censored_median(_v([10, 20], 2)) == math.inf
    assert censored_median(_v([10, 20, 30], 1)) == 25.0


def test_methods_are_ranked_within_their_class_and_controls_not_at_all():
    """none: b (median 5) before a (12); oracle: g alone, rank 1, though a control m needs fewer episodes than all."""
    rows = [Ranked("a", "none", _v([10, 12, 14])), Ranked("b", "none", _v([4, 5, 6])),
            Ranked("g", "oracle", _v([20, 30, 40])), Ranked("m", "oracle", _v([1, 1, 1]), control=True)]
    got = [(r.information, r.label, r.rank) for r in rank_within_classes(rows)]
    assert got == [("none", "b", 1), ("none", "a", 2), ("oracle", "g", 1), ("oracle", "m", None)]


def test_a_method_that_censors_most_runs_ranks_last_in_its_class_despite_a_low_mean():
    """a converges once in 3 runs (mean 2), b every run (mean 50): b ranks first."""
    rows = [Ranked("a", "none", _v([2], 2)), Ranked("b", "none", _v([40, 50, 60]))]
    assert [r.label for r in rank_within_classes(rows)] == ["b", "a"]


def _mixed() -> pd.DataFrame:
    frame = synthetic("mine", {"q": [100, 110, 120], "prioritized_sweeping": [10, 11, 12],
                               "dyna_sspfq_geo": [14, 15, 16], "memoriser_geo": [2, 3, 4]})
    info = {"q": "none", "prioritized_sweeping": "none", "dyna_sspfq_geo": "oracle", "memoriser_geo": "oracle"}
    frame["tags.qpp.information"] = frame["tags.qpp.preset"].map(info)
    return frame


def test_the_default_comparison_ranks_within_classes_when_they_are_mixed(tmp_path):
    """q and prioritized_sweeping (none) ranked 2 and 1, dyna_sspfq_geo (oracle) 1; memoriser_geo a method here
    (no declaration names it a control) and ranked in its class."""
    report = build_report(_mixed(), tmp_path / "out", bootstrap=50, comparisons=[])
    tables = md_tables(section(report.path.read_text(), "## Experiment mine"))
    ranking = next(t for t in tables if t and "rank" in t[0])
    got = {(r["information"], r["variant"]): r["rank"] for r in ranking}
    assert got == {("none", "prioritized_sweeping"): "1", ("none", "q"): "2", ("oracle", "memoriser_geo"): "1",
                   ("oracle", "dyna_sspfq_geo"): "2"}


def test_one_class_needs_no_ranking_table(tmp_path):
    """A comparison whose methods are all of one class shows no within-class ranking."""
    frame = _mixed()
    frame = frame[frame["tags.qpp.information"] == "none"]
    report = build_report(frame, tmp_path / "out", bootstrap=50, comparisons=[])
    assert "Ranked within each information class" not in report.path.read_text()


def test_beyond_ranks_within_classes_and_shows_the_control_unranked(tmp_path):
    """Beyond the paper on env1: prioritized_sweeping first of none, dyna_sspfq_geo first of oracle, the control
    memoriser_geo shown as a control without a rank."""
    frame = _mixed()
    frame["tags.qpp.experiment"] = "beyond_env1"
    text = build_report(frame, tmp_path / "out", bootstrap=50).path.read_text()
    tables = md_tables(section(text, "## Beyond the paper"))
    ranking = next(t for t in tables if t and "rank" in t[0])
    got = {r["variant"]: r["rank"] for r in ranking}
    assert got == {"prioritized_sweeping": "1", "q": "2", "dyna_sspfq_geo": "1",
                   "memoriser_geo": "control (not ranked)"}
