"""The comparison engine: declarations compose as the report reads them, the default comparison's numbers by hand,
the baseline's choice, censored runs in P(improvement) and in the curves' counts, the across-maps part (rliable),
figure sizes and the report's table of contents."""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import math  # noqa: E402
import re  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from qpp.report import build_report  # noqa: E402
from test_report import synthetic  # noqa: E402

CONF = Path(__file__).resolve().parent.parent / "conf"


def _compose_report(overrides=(), conf: Path = CONF):
    from hydra import compose, initialize_config_dir

    from qpp.config import register_configs

    register_configs()
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        return compose(config_name="report", overrides=list(overrides))


def _mine() -> pd.DataFrame:
    """Experiment mine on env1: q needs 10, 12, 14 episodes and one run censors; sspfq 3, 5 and one censors."""
    return synthetic("mine", {"q": [10, 12, None, 14], "sspfq": [3, None, 5]})


def _report(frame, tmp_path, **kw):
    return build_report(frame, tmp_path / "out", bootstrap=400, comparisons=[], **kw)


def test_declarations_compose_with_hydra_as_the_report_reads_them():
    """conf/report.yaml's comparisons composed by Hydra equal those read from the files, in the same order."""
    from qpp.report.compare import declared, read_declarations

    by_hydra = declared(_compose_report().report)
    by_files = read_declarations(CONF)
    assert [c.key for c in by_hydra][:3] == ["maps", "table1", "table2"]
    assert by_hydra == by_files
    table1 = next(c for c in by_hydra if c.key == "table1")
    assert (table1.experiments, table1.map, table1.baseline, table1.renderer) == (("table1",), ("env1",), "q",
                                                                                  "paper_table")


def test_a_declaration_with_an_unknown_key_is_refused_by_the_schema(tmp_path):
    """A typo in a comparison's file (basline) is a composition error naming the key, not an ignored field."""
    import shutil

    from hydra.errors import ConfigCompositionException

    conf = tmp_path / "conf"
    shutil.copytree(CONF, conf)
    (conf / "report" / "comparisons" / "mine.yaml").write_text("mine:\n  experiments: [mine]\n  basline: q\n")
    assert _compose_report(["report/comparisons=[table1]"], conf).report.comparisons.table1.baseline == "q"
    with pytest.raises(ConfigCompositionException, match="basline"):
        _compose_report(["report/comparisons=[table1,mine]"], conf)


def test_the_default_comparison_numbers_by_hand(tmp_path):
    """sspfq's mean 4 against q's 12 (converged runs): ratio 1/3 inside its interval; P(fewer) 8.5/12 by hand."""
    _report(_mine(), tmp_path)
    rows = pd.read_csv(tmp_path / "out" / "tables" / "mine.csv").set_index("label")
    q, s = rows.loc["q"], rows.loc["sspfq"]
    assert bool(q["baseline"]) and not bool(s["baseline"])
    assert (q["runs"], q["converged"], q["censored"], q["mean"], q["median"]) == (4, 3, 1, 12.0, 12.0)
    assert (s["runs"], s["converged"], s["censored"], s["mean"]) == (3, 2, 1, 4.0)
    assert q["sd"] == pytest.approx(2.0) and s["sd"] == pytest.approx(math.sqrt(2.0))
    assert q["ci_lo"] <= 12.0 <= q["ci_hi"] and 10.0 <= q["ci_lo"] and q["ci_hi"] <= 14.0
    assert s["ratio"] == pytest.approx(1 / 3)
    assert s["ratio_ci_lo"] <= 1 / 3 <= s["ratio_ci_hi"] and s["ratio_ci_hi"] < 1
    # sspfq's 3 and 5 beat all four q runs (8 wins); its censored run loses to q's three and ties q's censored one
    assert s["p_improvement"] == pytest.approx(8.5 / 12)
    assert math.isnan(q["p_improvement"])


def test_the_default_comparison_shows_censored_runs_at_their_cap(tmp_path):
    """The table's converged cell counts censored runs and names their cap; the section states the treatment."""
    report = _report(_mine(), tmp_path)
    assert "| q (baseline) | 4 | 3/4 converged; 1 censored at 100 |" in report.markdown
    assert "a censored run ranks above (needs more episodes than) every converged run" in report.markdown


def test_probability_of_improvement_counts_censored_runs_as_worse_and_tied():
    """Two censored sides tie (0.5); a converged run beats a censored one (1.0); rliable's count otherwise."""
    from qpp.report.stats import probability_of_improvement

    assert probability_of_improvement([], 3, [], 2) == pytest.approx(0.5)
    assert probability_of_improvement([50], 0, [], 4) == pytest.approx(1.0)
    assert probability_of_improvement([3, 5], 1, [10, 12, 14], 1) == pytest.approx(8.5 / 12)


def test_the_baseline_is_q_then_report_baseline_then_the_variant_with_most_runs():
    """q when present; report.baseline wins over q; without q the label with most runs (ties by name)."""
    from qpp.report.compare.select import baseline_of

    runs = pd.DataFrame({"label": ["q", "a", "a", "b", "b", "b"], "preset": ["q", "a", "a", "b", "b", "b"]})
    assert baseline_of(runs, None, None) == "q"
    assert baseline_of(runs, None, "a") == "a"
    assert baseline_of(runs, "b", "a") == "b"
    assert baseline_of(runs[runs["label"] != "q"], None, None) == "b"
    assert baseline_of(runs, None, "nope") is None


def test_an_unknown_baseline_is_named_and_the_comparison_is_partial(tmp_path):
    """report.baseline that no run has: the section says so and lists the variants; status partial."""
    report = _report(_mine(), tmp_path, baseline="dyna_q")
    assert "Baseline dyna\\_q has no runs here" in report.markdown
    assert next(s for s in report.sections if s.key == "mine").status == "partial"


def test_runs_still_training_are_the_runs_not_yet_converged():
    """Runs that converge at episodes 3 and 5 and one censored at 10 (all logging 20 episodes): 3, 2, 1, 0 runs."""
    from qpp.report.figures import mean_band
    from qpp.report.figures.paper import still_training

    series = {r: pd.Series(np.arange(1.0, 21.0), index=np.arange(1, 21)) for r in ("a", "b", "c")}
    kept = still_training(series, {"a": 3.0, "b": 5.0, "c": 10.0})
    n = mean_band(kept)["n"]
    assert [int(n[e]) for e in (1, 3, 4, 5, 6, 10)] == [3, 3, 2, 2, 1, 1]
    assert n.index.max() == 10


def _maps_frame() -> pd.DataFrame:
    """Three maps: q needs 10 episodes on every run, fast 5, slow censors half its runs and needs 20 otherwise."""
    parts = []
    for i, m in enumerate(("m1", "m2", "m3")):
        f = synthetic("sweep", {"q": [10 * (i + 1)] * 4, "fast": [5 * (i + 1)] * 4,
                                "slow": [20 * (i + 1), None, 20 * (i + 1), None]})
        f["tags.qpp.map"] = m
        f["run_id"] = f["run_id"] + f"-{m}"
        parts.append(f)
    return pd.concat(parts, ignore_index=True)


def test_across_maps_by_rliable_on_a_multi_map_frame(tmp_path):
    """IQM of the speed-up over q's median: q 1, fast 2 (every run twice as fast), slow 0.5 and 0 (censored) -> 0.25;
    P(fast needs fewer than q) = 1; intervals hold the point."""
    report = _report(_maps_frame(), tmp_path)
    rows = pd.read_csv(tmp_path / "out" / "tables" / "sweep_across.csv").set_index("label")
    assert rows.loc["q", "iqm"] == pytest.approx(1.0) and rows.loc["fast", "iqm"] == pytest.approx(2.0)
    assert rows.loc["slow", "iqm"] == pytest.approx(0.25)
    assert rows.loc["fast", "p_improvement"] == pytest.approx(1.0)
    assert rows.loc["slow", "p_improvement"] == pytest.approx(0.0)
    for label in rows.index:
        assert rows.loc[label, "iqm_ci_lo"] <= rows.loc[label, "iqm"] <= rows.loc[label, "iqm_ci_hi"]
    assert "**Censored runs score 0**" in report.markdown
    assert "sweep_across.png" in {p.name for p in report.figures}


def test_controls_are_rows_of_their_own_beside_the_variants(tmp_path):
    """A declared control (of the comparison's experiment, or of another) is a row marked control, compared with the
    baseline, and never also a variant."""
    from qpp.report.compare import Comparison

    frame = pd.concat([_mine(), synthetic("mine", {"memo": [1, 1]}), synthetic("other", {"dyna_q": [6, 6, 7]})],
                      ignore_index=True)
    frame["run_id"] = [f"r{i}" for i in range(len(frame))]
    cmp = Comparison(key="mine_c", title="Mine with controls", experiments=("mine",), columns=("runs", "ratio"),
                     figures=(), group=("map",), controls=({"variant": "dyna_q", "experiment": "other"},
                                                             {"variant": "memo"}))
    build_report(frame, tmp_path / "out", bootstrap=100, comparisons=[cmp])
    rows = pd.read_csv(tmp_path / "out" / "tables" / "mine_c.csv").set_index("label")
    assert sorted(rows.index) == ["control: dyna_q", "control: memo", "q", "sspfq"]
    assert bool(rows.loc["control: dyna_q", "control"]) and not bool(rows.loc["sspfq", "control"])
    assert rows.loc["control: dyna_q", "ratio"] == pytest.approx((19 / 3) / 12)
    assert rows.loc["control: memo", "ratio"] == pytest.approx(1 / 12)


def test_every_figure_is_at_most_2000_pixels_wide(tmp_path):
    """Eight variants on five maps: the facetted figures wrap, none wider than 2,000 px."""
    from PIL import Image

    parts = []
    for m in range(5):
        f = synthetic("wide", {f"variant_{k}": [10 + k, 12 + k, None] for k in range(8)})
        f["tags.qpp.map"] = f"map{m}"
        f["run_id"] = f["run_id"] + f"-{m}"
        parts.append(f)
    report = _report(pd.concat(parts, ignore_index=True), tmp_path)
    assert report.figures
    for path in report.figures:
        assert Image.open(path).size[0] <= 2000, path.name


def _github_anchor(heading: str) -> str:
    """GitHub's rule, written out here: shown text, lower case, only letters, digits, '-', '_' and spaces, spaces
    as '-'."""
    shown = re.sub(r"\\(.)", r"\1", heading).replace("&amp;", "&").replace("&lt;", "<").replace("&gt;", ">")
    return "".join(ch for ch in shown.lower() if ch.isalnum() or ch in "-_ ").replace(" ", "-")


def test_the_table_of_contents_links_every_section_to_its_heading(tmp_path):
    """Each contents link names a heading of the report by GitHub's anchor; every section heading is linked."""
    report = _report(pd.concat([_mine(), synthetic("table1", {"q": [10, 12], "q_pathnum": [8, 9]})]), tmp_path)
    text = report.markdown
    toc = text[text.index("## Contents"):text.index("\n## ", text.index("## Contents") + 5)]
    links = re.findall(r"\]\(#([^)]+)\)", toc)
    headings = [line[3:] for line in text.splitlines() if line.startswith("## ") and line != "## Contents"]
    anchors = {_github_anchor(h) for h in headings}
    assert links and set(links) <= anchors
    assert set(links) == anchors - {_github_anchor(h) for h in headings if h.startswith("Headline")}
    assert _github_anchor("Where the paper's design breaks") == "where-the-papers-design-breaks"
    assert text.index("## Headline") < text.index("## Contents") < text.index("## Where these numbers come from")


def test_a_run_without_a_label_tag_gets_the_label_its_params_give():
    """Runs logged before labels existed are labelled from their params (q[alpha=0.25]); a tag wins over them."""
    from conftest import compose_config
    from qpp.report.compare.select import labels
    from qpp.tracking import flatten_params

    rows = []
    for alpha in ("0.25", None):
        over = ["experiment=table1", "algorithm=q"] + ([f"algorithm.alpha={alpha}"] if alpha else [])
        rows.append({"preset": "q", **{f"params.{k}": v for k, v in flatten_params(compose_config(over)).items()}})
    frame = pd.DataFrame(rows + [{**rows[0], "tags.qpp.variant_label": "mine"}])
    assert labels(frame).tolist() == ["q[alpha=0.25]", "q", "mine"]


def test_the_information_column_reads_the_tag_else_the_class_of_the_params():
    """A run tagged qpp.information shows its tag; an older run without it, the class its params give."""
    from conftest import compose_config
    from qpp.report.compare.table import information_of
    from qpp.tracking import flatten_params

    params = {f"params.{k}": v for k, v in flatten_params(compose_config(["algorithm=sspfq_geo"])).items()}
    assert information_of(pd.DataFrame([params])) == "oracle"
    assert information_of(pd.DataFrame([{**params, "tags.qpp.information": "geometry"}])) == "geometry"
    assert information_of(pd.DataFrame([{"preset": "q"}])) == ""
