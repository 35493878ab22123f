"""A researcher's own experiment through the command line: a sweep kept apart with tracking.experiment gets a full
comparison section from the one report command (it used to get "0 tables"); a bad declaration is one line."""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

from pathlib import Path  # noqa: E402

import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from conftest import run_pipeline  # noqa: E402
from test_report import run_report  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def mine(tmp_path_factory) -> str:
    """A store holding experiment mine: table1's sweep at alpha 0.25, seeds 0 and 1 (q and q_pathnum)."""
    root = tmp_path_factory.mktemp("mine")
    uri = "sqlite:///" + str(root / "mlflow.db")
    proc = run_pipeline(["-m", "experiment=table1", "seed=0,1", "algorithm.alpha=0.25", "tracking.experiment=mine",
                         f"tracking.uri={uri}", f"hydra.sweep.dir={root / 'sweep'}"], cwd=ROOT, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return uri


def test_a_users_experiment_gets_a_comparison_with_tables_and_figures(mine, tmp_path):
    """report.experiments=[mine]: exit 0, both variants by their labels against q's, its CSV and its three figures."""
    out = tmp_path / "rep"
    proc = run_report([f"tracking.uri={mine}", "report.experiments=[mine]", f"report.out={out}"], cwd=ROOT, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "(3 figures, 1 tables" in proc.stderr
    text = (out / "REPORT.md").read_text()
    assert "## Experiment mine" in text and "Baseline: **q\\[alpha=0.25\\]**" in text
    assert "| q\\[alpha=0.25\\] (baseline) | 2 | 2/2 converged" in text
    rows = pd.read_csv(out / "tables" / "mine.csv")
    assert sorted(rows["label"]) == ["q[alpha=0.25]", "q_pathnum[alpha=0.25]"] and rows["runs"].tolist() == [2, 2]
    assert sorted(p.name for p in (out / "figures").iterdir()) == ["mine_curves.png", "mine_episodes.png",
                                                                    "mine_pareto_env1.png"]
    assert "## Table 1:" not in text  # the declared sections of experiments not asked for are left out


def test_report_baseline_chooses_the_baseline_on_the_command_line(mine, tmp_path):
    """report.baseline=q_pathnum (a preset): its variant is the baseline; the ratio is q's mean over its mean."""
    out = tmp_path / "rep"
    proc = run_report([f"tracking.uri={mine}", "report.experiments=[mine]", "report.baseline=q_pathnum",
                       f"report.out={out}"], cwd=ROOT, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = pd.read_csv(out / "tables" / "mine.csv").set_index("label")
    q, base = rows.loc["q[alpha=0.25]"], rows.loc["q_pathnum[alpha=0.25]"]
    assert bool(base["baseline"]) and not bool(q["baseline"])
    assert q["ratio"] == pytest.approx(q["mean"] / base["mean"])


def test_an_unknown_renderer_is_one_line_and_exit_status_2(mine, tmp_path):
    """A declaration naming a renderer that does not exist: one error line naming the key, nothing written."""
    out = tmp_path / "rep"
    proc = run_report([f"tracking.uri={mine}", "report.comparisons.table1.renderer=nope", f"report.out={out}"],
                      cwd=ROOT, timeout=900)
    assert proc.returncode == 2
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert errors == ["error: report.comparisons.table1.renderer=nope: no such renderer (one of: ablation, "
                      "baselines, beyond, criteria, design_breaks, generalisation, maps, movingai, paper_table, "
                      "readings, scaling, table4_family, transplant, tuned; null draws it with the engine)"]
    assert "Traceback" not in proc.stderr and not out.exists()
