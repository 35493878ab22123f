"""The report stage: tables equal the logged runs, censored and failed runs handled, figures, clear errors.

A module fixture fills a temporary MLflow store with small real runs (`qpp.run.run_job` on the
paper's experiments, ``train.max_episodes`` small enough that some runs censor), adds a FAILED and a
RUNNING run, and runs ``python -m pipelines.report`` on it once; the tests read that report and recompute
its numbers with pandas from ``mlflow.search_runs``. Tests of single behaviours (verdicts, escaping,
atomic writing, scaling slopes) build reports from small synthetic runs frames instead.
"""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import datetime as dt  # noqa: E402
import math  # noqa: E402
import re  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from types import SimpleNamespace  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from scipy.stats import mannwhitneyu  # noqa: E402

from conftest import compose_config  # noqa: E402
from qpp.report import ReportError, build_report  # noqa: E402
from qpp.report.md import esc, fmt_p, slug  # noqa: E402

MAX_EPISODES = 280
"""Small enough that some q runs on env1 censor under CRITERION (they need about 250-290 episodes there)."""

CRITERION = "identical"
"""The store's headline convergence criterion: under `length` (the default) every q run converges by
MAX_EPISODES, and the tests of censored runs need some censored."""

SEEDS = (0, 1, 2)

JOBS = (
    ("table1", ("q", "q_pathnum"), SEEDS, ()),
    ("table2", ("q", "sspfq"), SEEDS, ()),
    ("table3", ("sspfq", "dyna_sspfq"), SEEDS, ()),
    ("table4", ("q", "dyna_q"), SEEDS, ()),
    ("ablation_ladder", ("ladder_04_LCS", "ladder_05_T", "ladder_06_P"), (0, 1), ("algorithm=q",)),
    ("ablation_loo", ("loo_full", "loo_no_D"), (0, 1), ("algorithm=dyna_sspfq",)),
)
"""(experiment, presets or ablation members, seeds, extra overrides) of the module's store."""

TABLES = {"table1": ("q_pathnum", "q"), "table2": ("q", "sspfq"), "table3": ("sspfq", "dyna_sspfq"),
          "table4": ("q", "dyna_q")}
"""Each paper table's presets, in the paper's row order (the first of the pair in the p-value is the improved)."""

IMPROVED = {"table1": "q_pathnum", "table2": "sspfq", "table3": "dyna_sspfq", "table4": "dyna_q"}

FIGURES = ("fig1_env1_env2.png", "fig2_table1.png", "fig3_env1.png", "fig4_env1.png", "fig5_env2.png",
           "ablation.png")


# --------------------------------------------------------------------------------------------------
# helpers


def run_report(args, cwd, timeout=300) -> subprocess.CompletedProcess:
    """``python -m pipelines.report ARGS`` in `cwd`, output captured."""
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}
    env.pop("HYDRA_FULL_ERROR", None)
    return subprocess.run([sys.executable, "-m", "pipelines.report", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def section(text: str, heading: str) -> str:
    """The markdown from the line starting with `heading` to the next heading of the same or higher level."""
    level = len(heading) - len(heading.lstrip("#"))
    start = text.index("\n" + heading) + 1
    stop = re.search(r"\n#{1,%d} " % level, text[start + 1:])
    return text[start: start + 1 + stop.start()] if stop else text[start:]


def unescape(cell: str) -> str:
    return re.sub(r"\\(.)", r"\1", cell).replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&")


def md_tables(text: str) -> list[list[dict[str, str]]]:
    """Every pipe table of `text` as a list of rows {header: unescaped cell}."""
    tables, block = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            block.append(line)
            continue
        if len(block) >= 2:
            split = [[unescape(c.strip()) for c in re.split(r"(?<!\\)\|", row.strip())[1:-1]] for row in block]
            tables.append([dict(zip(split[0], row)) for row in split[2:]])
        block = []
    return tables


def row_of(table: list[dict[str, str]], key: str, value: str) -> dict[str, str]:
    matches = [r for r in table if r.get(key) == value]
    assert len(matches) == 1, f"no single row with {key} = {value}: {table}"
    return matches[0]


def f2(x: float) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.2f}"


def i0(x: float) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{int(x)}"


def search_runs(uri: str, experiment: str) -> pd.DataFrame:
    """``mlflow.search_runs`` of one experiment of the store at `uri` (global tracking URI set, then reset)."""
    import mlflow

    previous = mlflow.get_tracking_uri()
    mlflow.set_tracking_uri(uri)
    try:
        return mlflow.search_runs(experiment_names=[experiment], output_format="pandas")
    finally:
        mlflow.set_tracking_uri(previous)


def finished(uri: str, experiment: str, preset: str | None = None) -> pd.DataFrame:
    df = search_runs(uri, experiment)
    df = df[df["status"] == "FINISHED"]
    return df if preset is None else df[df["tags.qpp.preset"] == preset]


def converged_values(df: pd.DataFrame, prefix: str = "") -> pd.Series:
    return df.loc[df[f"metrics.{prefix}converged"] == 1, f"metrics.{prefix}episodes_to_convergence"]


def synthetic(experiment: str, episodes: dict[str, list], cap: int = 100, **metrics) -> pd.DataFrame:
    """A runs frame in mlflow.search_runs columns: per preset one FINISHED run per value (None = censored)."""
    rows = []
    for preset, values in episodes.items():
        for seed, e in enumerate(values):
            row = {"run_id": f"{experiment}-{preset}-{seed}", "experiment_id": "1", "status": "FINISHED",
                   "start_time": pd.Timestamp("2026-01-01", tz="UTC") + pd.Timedelta(seconds=len(rows)),
                   "tags.qpp.experiment": experiment, "tags.qpp.preset": preset, "tags.qpp.map": "env1",
                   "tags.qpp.seed": str(seed), "params.train.max_episodes": str(cap),
                   "metrics.converged": 0.0 if e is None else 1.0, "metrics.path_optimal": 1.0,
                   "metrics.path_over_optimal": 1.0, "metrics.train_seconds": 0.5, "metrics.env_steps": 1000.0,
                   "metrics.q_updates": 1000.0, "metrics.optimal_length": 38.0,
                   "metrics.n_episodes": float(cap) if e is None else float(e + 9)}  # as train() stops
            if e is not None:
                row["metrics.episodes_to_convergence"] = float(e)
            row.update({f"metrics.{k}": v(preset, seed) if callable(v) else v for k, v in metrics.items()})
            rows.append(row)
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------------------
# the module's store and report


@pytest.fixture(scope="module")
def filled(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """A store of small real runs of Tables 1-4 and the ablations, one FAILED and one RUNNING run, and its report."""
    from qpp.run import run_job
    from qpp import tracking

    root = tmp_path_factory.mktemp("report")
    uri = "sqlite:///" + str(root / "mlflow.db")
    for experiment, members, seeds, extra in JOBS:
        for member in members:
            choice = f"ablation={member}" if experiment.startswith("ablation") else f"algorithm={member}"
            for seed in seeds:
                cfg = compose_config([f"experiment={experiment}", *extra, choice, f"seed={seed}",
                                      f"train.max_episodes={MAX_EPISODES}", f"convergence.criterion={CRITERION}",
                                      f"tracking.uri={uri}"])
                assert run_job(cfg, show_progress=False)["status"] == "FINISHED"
    client = tracking.client(uri)
    table1 = client.get_experiment_by_name("table1").experiment_id
    tags = {"qpp.experiment": "table1", "qpp.preset": "q", "qpp.map": "env1"}
    failed = client.create_run(table1, tags={**tags, "qpp.seed": "7"}, run_name="q-env1-s7")
    client.log_metric(failed.info.run_id, "episodes_to_convergence", 1.0)  # must not count
    client.log_metric(failed.info.run_id, "converged", 1.0)
    client.set_terminated(failed.info.run_id, "FAILED")
    client.create_run(table1, tags={**tags, "qpp.seed": "8"}, run_name="q-env1-s8")  # left RUNNING
    out = root / "reports"
    proc = run_report([f"tracking.uri={uri}", f"report.out={out}", "report.bootstrap=2000"], cwd=root)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return SimpleNamespace(uri=uri, root=root, out=out, proc=proc, text=(out / "REPORT.md").read_text())


# --------------------------------------------------------------------------------------------------
# tables equal the logged runs


def test_bootstrap_interval_is_the_central_95_percent_of_resampled_means():
    """bootstrap_ci at level 0.95 is the 2.5 and 97.5 percentiles of the means of the same resamples."""
    from qpp.report.stats import bootstrap_ci

    a = np.arange(1.0, 11.0)
    lo, hi = bootstrap_ci(a, 2000, np.random.default_rng(0))
    means = a[np.random.default_rng(0).integers(0, a.size, size=(2000, a.size))].mean(axis=1)
    assert (lo, hi) == tuple(float(x) for x in np.percentile(means, [2.5, 97.5]))


def test_censored_runs_rank_above_a_run_converged_at_the_cap():
    """Censored runs enter the Mann-Whitney test as censor_at + 1, above every converged run, also one that
    converged at the cap itself (patience 1): U of [100] against one censored run is 0, p as scipy's."""
    from qpp.report.stats import mann_whitney_censored

    u, p = mann_whitney_censored([100.0], 0, [], 1, censor_at=100)
    expected = mannwhitneyu([100.0], [101.0], alternative="two-sided")
    assert (u, p) == (0.0, float(expected.pvalue))


@pytest.mark.parametrize("key", sorted(TABLES))
def test_table_numbers_equal_values_recomputed_from_mlflow(filled, key):
    """Each paper table's mean, SD, max, min, median, CI, counts, path and time columns match pandas on search_runs."""
    number = key[-1]
    text = section(filled.text, f"## Table {number}:")
    layout, details = md_tables(text)[:2]
    for preset in TABLES[key]:
        df = finished(filled.uri, key, preset)
        e = converged_values(df)
        row = row_of(layout, "preset", preset)
        assert (row["our mean"], row["our SD"], row["our max"], row["our min"]) == (
            f2(e.mean()), f2(e.std(ddof=1)) if len(e) > 1 else "–", i0(e.max()), i0(e.min()))
        d = row_of(details, "preset", preset)
        assert d["runs"] == str(len(df))
        assert d["converged"].startswith(f"{len(e)}/{len(df)} converged")
        assert d["median"] == ("–" if e.empty else f"{e.median():.1f}")
        if len(e) >= 2:  # a bootstrap interval of the mean lies between min and max and holds the mean
            lo, hi = map(float, d["95% CI of mean"].strip("[]").split(","))
            assert e.min() <= lo <= e.mean() <= hi <= e.max()
        else:
            assert d["95% CI of mean"] == "–"
        opt = df["metrics.path_optimal"]
        assert d["optimal path"] == f"{int((opt == 1).sum())}/{int(opt.notna().sum())}"
        over = df["metrics.path_over_optimal"].dropna()
        assert d["mean path / optimal"].split(" ")[0] == ("–" if over.empty else f"{over.mean():.3f}")
        assert d["mean train s"] == f"{df['metrics.train_seconds'].mean():.3f}"


@pytest.mark.parametrize("key", sorted(TABLES))
def test_mann_whitney_p_equals_scipy_on_converged_runs(filled, key):
    """The table's two-sided Mann-Whitney p is scipy's on the converged runs of the two variants."""
    text = section(filled.text, f"## Table {key[-1]}:")
    improved = IMPROVED[key]
    baseline = next(p for p in TABLES[key] if p != improved)
    a = converged_values(finished(filled.uri, key, improved))
    b = converged_values(finished(filled.uri, key, baseline))
    line = next(line for line in text.splitlines() if line.startswith("Mann-Whitney U"))
    p = mannwhitneyu(a, b, alternative="two-sided").pvalue if len(a) and len(b) else math.nan
    assert re.search(r"\bp = (\S+?) \(n", line).group(1) == fmt_p(p)
    assert f"(n = {len(a)}, {len(b)})" in line


def test_censored_runs_are_counted_and_not_averaged(filled):
    """Censored runs appear as 'k censored at N' and the mean is over converged runs only."""
    seen = 0
    for key, presets in TABLES.items():
        text = section(filled.text, f"## Table {key[-1]}:")
        layout, details = md_tables(text)[:2]
        for preset in presets:
            df = finished(filled.uri, key, preset)
            censored = int((df["metrics.converged"] == 0).sum())
            if not censored:
                continue
            seen += 1
            assert "metrics.episodes_to_convergence" not in df or df.loc[
                df["metrics.converged"] == 0, "metrics.episodes_to_convergence"].isna().all()
            assert f"{censored} censored at {MAX_EPISODES}" in row_of(details, "preset", preset)["converged"]
            e = converged_values(df)
            as_cap = pd.concat([e, pd.Series([MAX_EPISODES] * censored)]).mean()
            mean = row_of(layout, "preset", preset)["our mean"]
            assert mean == f2(e.mean())
            assert mean != f2(as_cap)
    assert seen, "the store has no censored run: lower MAX_EPISODES"


def test_transfer_table_shows_the_env1_phase_as_context(filled):
    """Table 4 lists phase 1 (source/...) converged counts and means beside the env2 phase."""
    text = section(filled.text, "## Table 4:")
    phase1 = next(t for t in md_tables(text) if t and "converged on env1" in t[0])
    for preset in ("q", "dyna_q"):
        df = finished(filled.uri, "table4", preset)
        e = converged_values(df, "source/")
        row = row_of(phase1, "preset", preset)
        assert row["converged on env1"].startswith(f"{len(e)}/{len(df)} converged")
        assert row["mean"] == f2(e.mean())


def test_failed_and_running_runs_are_excluded_and_counted_in_the_header(filled):
    """The FAILED and the RUNNING run are counted in the metadata and left out of Table 1."""
    header = md_tables(section(filled.text, "## Where these numbers come from"))[0]
    row = row_of(header, "experiment", "table1")
    assert (row["used (FINISHED)"], row["FAILED"], row["RUNNING"], row["KILLED"]) == ("6", "1", "1", "0")
    details = md_tables(section(filled.text, "## Table 1:"))[1]
    assert row_of(details, "preset", "q")["runs"] == "3"


def test_ladder_and_leave_one_out_effects_are_differences_of_means(filled):
    """A rung's effect is its mean minus its parent's; a leave-one-out effect is member minus full."""
    def effect(row, column):
        return row[column].split(" ")[0]  # without the censoring mark

    ladder = md_tables(section(filled.text, "### Ablation ladder"))[0]
    mean = {p: converged_values(finished(filled.uri, "ablation_ladder", p)).mean()
            for p in ("ladder_04_LCS", "ladder_05_T", "ladder_06_P")}
    assert row_of(ladder, "rung", "05 +T")["vs"] == "04 +S"
    assert effect(row_of(ladder, "rung", "05 +T"), "own effect (Δ mean)") == f2(mean["ladder_05_T"] -
                                                                               mean["ladder_04_LCS"])
    assert effect(row_of(ladder, "rung", "06 +P"), "own effect (Δ mean)") == f2(mean["ladder_06_P"] -
                                                                               mean["ladder_05_T"])
    assert row_of(ladder, "rung", "04 +S")["vs"] == "03 +C (not run)"
    assert row_of(ladder, "rung", "04 +S")["own effect (Δ mean)"] == "–"
    loo = md_tables(section(filled.text, "### Leave-one-out"))[0]
    full = converged_values(finished(filled.uri, "ablation_loo", "loo_full")).mean()
    no_d = converged_values(finished(filled.uri, "ablation_loo", "loo_no_D")).mean()
    assert effect(row_of(loo, "member", "-D"), "effect of removing (member − full)") == f2(no_d - full)


def test_every_figure_is_written_as_a_png_of_sensible_size(filled):
    """fig1-fig5 and the ablation chart exist, start with the PNG signature and are larger than 200 px."""
    import matplotlib.image

    for name in FIGURES:
        path = filled.out / "figures" / name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        height, width = matplotlib.image.imread(path).shape[:2]
        assert height > 200 and width > 200, (name, width, height)
        assert f"(figures/{name})" in filled.text


def test_the_report_marks_experiments_missing_from_the_store(filled):
    """Baselines, Moving AI and scaling were not run: each says so with its command, and the header says partial."""
    assert "**Partial report.**" in filled.text
    for name in ("baselines", "movingai", "scaling"):
        assert f"**Not run:** `python -m pipelines.train -m experiment={name}`" in filled.text


def test_header_names_the_command_commit_store_and_date(filled):
    """The metadata (after the headline and the contents) state the command, the git commit, the tracking URI
    and the date."""
    head = section(filled.text, "## Where these numbers come from")
    assert filled.text.index("## Headline") < filled.text.index("## Contents") < filled.text.index(head)
    assert f"- Command: `python -m pipelines.report tracking.uri={filled.uri}" in head
    assert re.search(r"- Code: commit `([0-9a-f]{40}(-dirty)?|unknown)`", head)
    assert f"- MLflow tracking URI: `{filled.uri}`" in head
    assert re.search(r"- Date: \d{4}-\d\d-\d\d \d\d:\d\d UTC", head)


def test_deviations_and_readings_list_the_spec_choices(filled):
    """The readings section names the choices the numbers depend on, and the values found in the runs."""
    text = section(filled.text, "## Deviations and readings")
    for topic in ("Eq. 4-5", "Eq. 8", "line 10", "case iii", "Sub-targets", "Chain count", "Dyna-2 rollouts",
                  "env1 and env2", "Convergence criterion", "Episode length", "Ties", "Statistics"):
        assert topic in text, topic
    assert f"max\\_episodes: {MAX_EPISODES} (" in text


# --------------------------------------------------------------------------------------------------
# errors and partial stores


def test_empty_store_is_a_one_line_error_with_exit_2(tmp_store, tmp_path):
    """A store without runs: exit status 2, one 'error:' line, no traceback, no output folder."""
    out = tmp_path / "reports"
    proc = run_report([f"tracking.uri={tmp_store}", f"report.out={out}"], cwd=tmp_path)
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: no runs in the MLflow store"), proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert not out.exists()


def test_requested_experiment_without_runs_is_a_clear_error(filled, tmp_path):
    """report.experiments naming an experiment with no runs raises ReportError naming it and the ones found."""
    with pytest.raises(ReportError, match=r"no runs of experiment table9 .*it has: ablation_ladder"):
        build_report(filled.uri, tmp_path / "r", experiments=["table9"])
    assert not (tmp_path / "r").exists()


def test_partial_store_marks_the_missing_tables(filled, tmp_path):
    """A store holding only Table 1 reports it and marks Tables 2-4 'not run' with their commands."""
    runs = search_runs(filled.uri, "table1")
    report = build_report(runs, tmp_path / "r", tracking_uri=filled.uri, bootstrap=200)
    text = report.path.read_text()
    for n in (2, 3, 4):
        assert f"**Not run:** `python -m pipelines.train -m experiment=table{n}`" in section(text, f"## Table {n}:")
    assert md_tables(section(text, "## Table 1:"))[0]
    assert (report.out / "figures" / "fig2_table1.png").is_file()
    assert not (report.out / "figures" / "fig3_env1.png").exists()
    assert {"table2", "table3", "table4"} <= set(report.missing)


def test_runs_lacking_a_metric_do_not_crash_the_report(filled, tmp_path):
    """Runs of an older schema (metrics missing) give a report that counts them as missing and says so."""
    runs = search_runs(filled.uri, "table1")
    runs = runs.drop(columns=["metrics.train_seconds", "metrics.path_over_optimal", "metrics.path_optimal"])
    first = runs.index[runs["status"] == "FINISHED"][0]
    runs.loc[first, "metrics.converged"] = np.nan
    runs.loc[first, "metrics.episodes_to_convergence"] = np.nan
    report = build_report(runs, tmp_path / "r", experiments=["table1"], tracking_uri=filled.uri, bootstrap=200)
    text = report.path.read_text()
    assert "Could not be built" not in text
    assert "lack metric train\\_seconds" in text
    details = md_tables(section(text, "## Table 1:"))[1]
    preset = runs.loc[first, "tags.qpp.preset"]
    assert "1 without convergence metrics" in row_of(details, "preset", preset)["converged"]
    assert row_of(details, "preset", preset)["optimal path"] == "not logged"


def test_unwritable_output_folder_is_a_clear_error(tmp_path):
    """An output folder that cannot be created raises a one-line ReportError naming it."""
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    runs = synthetic("table1", {"q": [10, 12], "q_pathnum": [8, 9]})
    with pytest.raises(ReportError, match=r"cannot write the report to .*file/reports") as info:
        build_report(runs, blocker / "reports", bootstrap=50)
    assert "\n" not in str(info.value)


def test_an_error_while_writing_leaves_the_previous_report_intact(tmp_path, monkeypatch):
    """A failure half-way leaves the old REPORT.md and foreign files as they were and no temporary folder."""
    from qpp.report import figures

    out = tmp_path / "reports"
    runs = synthetic("table1", {"q": [10, 12, 14], "q_pathnum": [8, 9, 11]})
    build_report(runs, out, bootstrap=50)
    (out / "KEEP.txt").write_text("mine")
    before = (out / "REPORT.md").read_bytes()
    calls = []

    def failing_save(fig, path, dpi=figures.DPI):
        calls.append(path)
        if len(calls) == 2:
            raise RuntimeError("disk on fire")
        return original(fig, path, dpi)

    original = figures.save
    monkeypatch.setattr(figures, "save", failing_save)
    two_figures = pd.concat([synthetic("table1", {"q": [30, 31], "q_pathnum": [5, 6]}),
                             synthetic("table2", {"q": [30, 31], "sspfq": [5, 6]})], ignore_index=True)
    with pytest.raises(RuntimeError, match="disk on fire"):
        build_report(two_figures, out, bootstrap=50)
    assert len(calls) == 2
    assert (out / "REPORT.md").read_bytes() == before
    assert (out / "KEEP.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["reports"]
    monkeypatch.setattr(figures, "save", original)
    build_report(synthetic("table1", {"q": [30, 31], "q_pathnum": [5, 6]}), out, bootstrap=50)
    assert (out / "REPORT.md").read_bytes() != before and (out / "KEEP.txt").read_text() == "mine"


# --------------------------------------------------------------------------------------------------
# single behaviours on synthetic runs


def test_verdict_says_plainly_when_the_direction_does_not_reproduce(tmp_path):
    """When the baseline needs fewer episodes than the paper's improved variant, the verdict says so."""
    runs = synthetic("table1", {"q": [100 + i for i in range(12)], "q_pathnum": [150 + i for i in range(12)]})
    text = build_report(runs, tmp_path / "r", bootstrap=500).path.read_text()
    verdict = next(line for line in section(text, "## Table 1:").splitlines() if line.startswith("**Verdict:**"))
    assert "Direction does not reproduce: q needs fewer episodes than q\\_pathnum" in verdict
    assert "size does not" in verdict


def test_verdict_reproduces_direction_and_size_when_our_ratio_covers_the_papers(tmp_path):
    """Our ratio of means near the paper's 0.89x with a clear difference: direction and size reproduce."""
    gen = np.random.default_rng(1)
    q = list(np.round(gen.normal(350, 10, 50)))
    runs = synthetic("table1", {"q": q, "q_pathnum": list(np.round(np.array(q) * 0.892))})
    text = build_report(runs, tmp_path / "r", bootstrap=2000).path.read_text()
    verdict = next(line for line in section(text, "## Table 1:").splitlines() if line.startswith("**Verdict:**"))
    assert verdict.startswith("**Verdict:** Direction reproduces (q\\_pathnum needs fewer episodes, p = ")
    assert "size reproduces" in verdict
    assert "Caution" not in verdict


def test_verdict_warns_when_runs_are_censored(tmp_path):
    """Censored runs in a table add a caution that means are over converged runs only."""
    runs = synthetic("table2", {"q": [300, 310, None, None], "sspfq": [50, 55, 60, 52]}, cap=400)
    text = build_report(runs, tmp_path / "r", bootstrap=200).path.read_text()
    table2 = section(text, "## Table 2:")
    assert "Caution: 2 of 8 runs are censored" in table2
    assert "2/4 converged; 2 censored at 400" in table2


def test_bootstrap_intervals_are_seeded(tmp_path):
    """The same seed gives the same report; another seed moves the bootstrap intervals."""
    runs = synthetic("table1", {"q": [100, 120, 130, 90, 111], "q_pathnum": [80, 95, 70, 88, 99]})
    now = dt.datetime(2026, 1, 1, tzinfo=dt.timezone.utc)
    a = build_report(runs, tmp_path / "a", bootstrap=500, seed=3, now=now).path.read_text()
    b = build_report(runs, tmp_path / "b", bootstrap=500, seed=3, now=now).path.read_text()
    c = build_report(runs, tmp_path / "c", bootstrap=500, seed=4, now=now).path.read_text()
    assert a == b
    ci = [row_of(md_tables(section(t, "## Table 1:"))[1], "preset", "q")["95% CI of mean"] for t in (a, c)]
    assert ci[0] != ci[1]


def test_names_are_escaped_in_markdown_and_slugged_in_file_names(tmp_path):
    """A preset name with markdown characters keeps its table intact; slugs keep only safe characters."""
    assert esc("a|b*c_d`e<f") == "a\\|b\\*c\\_d\\`e&lt;f"
    assert slug("../we ird|name*.png") == "we-ird-name-.png"
    assert slug("...") == "x"
    runs = synthetic("baselines", {"q": [10, 11], "we|ird_*<b>`x": [12, 13]})
    text = build_report(runs, tmp_path / "r", bootstrap=50).path.read_text()
    table = md_tables(section(text, "## Classical baselines"))[0]
    assert [r["preset"] for r in table] == ["q", "we|ird_*<b>`x"]
    assert all(len(r) == len(table[0]) for r in table)
    assert "<b>" not in text


def test_scaling_slopes_are_loglog_least_squares_fits(tmp_path):
    """With env steps = free_cells^1.5 exactly, the scaling table's slope is 1.50; the figure is written."""
    sizes = (8, 16, 32)
    runs = synthetic("scaling", {"q": [10] * 3, "ssq": [20] * 3},
                     free_cells=lambda p, s: float(sizes[s] ** 2 * 0.8),
                     env_steps=lambda p, s: float((sizes[s] ** 2 * 0.8) ** 1.5))
    runs["params.map.random.size"] = [str(sizes[s]) for s in list(range(3)) * 2]
    report = build_report(runs, tmp_path / "r", bootstrap=50)
    table = md_tables(section(report.path.read_text(), "## Scaling"))[0]
    assert row_of(table, "preset", "q")["slope: environment steps"] == "1.50"
    assert row_of(table, "preset", "q")["slope: episodes to convergence"] == "0.00"
    assert (report.out / "figures" / "scaling.png").read_bytes()[:4] == b"\x89PNG"


def test_scaling_says_what_stopped_each_run_and_counts_every_update(tmp_path):
    """Each censored scaling run is put down to the limit it reached: its logged episode cap (train.episodes_per_cell),
    its step budget (metric step_budget) or train.max_total_updates (real + planning + chain updates); the updates
    column adds planning updates (prioritized sweeping has no real ones) and updates / s is their sum over the
    seconds; the limits are stated from the params."""
    runs = synthetic("scaling", {"prioritized_sweeping": [10, None, None, None]}, cap=2000)
    runs["params.map.random.size"] = "16"
    runs["metrics.free_cells"] = 205.0
    runs["params.train.episodes_per_cell"] = "20"
    runs["params.train.steps_per_cell_length"] = "30"
    runs["params.train.max_total_updates"] = "1000"
    runs["metrics.episode_cap"] = 4100.0
    runs["metrics.step_budget"] = 5000.0
    runs["metrics.q_updates"] = 0.0
    runs["metrics.planning_updates"] = [400.0, 400.0, 1000.0, 400.0]  # run 2 reaches the update budget
    runs["metrics.env_steps"] = [100.0, 5000.0, 200.0, 300.0]  # run 1 reaches the step budget
    runs["metrics.n_episodes"] = [20.0, 50.0, 60.0, 4100.0]  # run 3 reaches the episode cap
    runs["metrics.train_seconds"] = 0.5
    text = section(build_report(runs, tmp_path / "r", bootstrap=50).path.read_text(), "## Scaling")
    costs = md_tables(text)[1]
    row = row_of(costs, "preset", "prioritized_sweeping")
    assert row["stopped by"] == "converged 1, episode cap 1, step budget 1, update budget 1"
    assert row["mean Q updates (all)"] == "550" and row["updates / s"] == "1100"  # 2200 updates / 2 s
    assert "an episode cap of ceil(20 x free cells)" in text and "at most 1000 Q updates" in text
    assert "ceil(30 x free cells x the optimal path's moves)" in text


def test_scaling_kinds_are_told_apart_and_sized_by_map_size(tmp_path):
    """Generated maps (param map.size, map.kind) are sized by map.size and each preset gets one row a kind."""
    runs = synthetic("scaling_kinds", {"q": [10, 20, 30, 40]})
    runs["params.map.size"] = ["16", "32", "16", "32"]
    runs["params.map.kind"] = ["maze", "maze", "rooms", "rooms"]
    runs["metrics.free_cells"] = [100.0, 400.0, 90.0, 500.0]
    report = build_report(runs, tmp_path / "r", bootstrap=50, experiments=["scaling_kinds"])
    text = section(report.path.read_text(), "## Scaling with map size: generated mazes and rooms")
    slopes = md_tables(text)[0]
    assert {r["preset"] for r in slopes} == {"q · maze", "q · rooms"}
    assert row_of(slopes, "preset", "q · maze")["sizes"] == "16, 32"
    assert (report.out / "figures" / "scaling_kinds.png").read_bytes()[:4] == b"\x89PNG"


def test_scaling_keeps_one_variant_and_shows_the_others_apart(tmp_path):
    """Runs of an older config of the scaling experiment (another episode cap, not from the experiment's own sweep)
    beside those of its sweep are not pooled into the scaling tables: each cell keeps its sweep's runs and the others
    get a table of their own, named by the key that differs. Two variants that nothing tells apart are refused."""
    runs = synthetic("scaling", {"q": [10, 10, 500, 500]}, free_cells=100.0)
    runs["params.algorithm.name"] = "q"
    runs["params.map.random.size"] = "16"
    runs["params.train.episodes_per_cell"] = ["20", "20", "5", "5"]
    runs["tags.qpp.overrides"] = ["", "", "train.episodes_per_cell=5", "train.episodes_per_cell=5"]
    text = section(build_report(runs, tmp_path / "r", bootstrap=50).path.read_text(), "## Scaling")
    costs = md_tables(text)[1]
    assert row_of(costs, "preset", "q")["runs"] == "2"
    assert row_of(costs, "preset", "q")["median episodes (converged)"] == "10.0"
    assert "Other variants in experiment scaling" in text and r"q (train.episodes\_per\_cell=5)" in text

    runs["tags.qpp.overrides"] = None  # untagged: which one is declared cannot be told without conf/
    runs = pd.concat([runs, synthetic("baselines", {"q": [10, 11]})], ignore_index=True)
    text = section(build_report(runs, tmp_path / "r2", bootstrap=50).path.read_text(), "## Scaling")
    assert "Refused" in text and r"train.episodes\_per\_cell" in text and "| q |" not in text


# --------------------------------------------------------------------------------------------------
# the extra studies from real runs


@pytest.mark.slow
def test_movingai_and_scaling_sections_from_real_runs(tmp_path):
    """Real Moving AI and random-map runs give the movingai table, the scaling slopes and both scaling figures."""
    from qpp.run import run_job

    uri = "sqlite:///" + str(tmp_path / "mlflow.db")
    for preset in ("q", "ssq"):
        for seed in (0, 1):
            cfg = compose_config([f"algorithm={preset}", "map=empty-8-8", f"seed={seed}", "tracking.experiment=movingai",
                                  f"tracking.uri={uri}"])
            run_job(cfg, show_progress=False)
            for size in (6, 10, 14):
                cfg = compose_config([f"algorithm={preset}", "map=random", f"map.random.size={size}", f"seed={seed}",
                                      "tracking.experiment=scaling", f"tracking.uri={uri}"])
                run_job(cfg, show_progress=False)
    report = build_report(uri, tmp_path / "r", experiments=["movingai", "scaling"], bootstrap=200)
    text = report.path.read_text()
    moving = md_tables(section(text, "## Moving AI"))[0]
    assert {r["preset"] for r in moving} == {"q", "ssq"} and moving[0]["map"] == "empty-8-8"
    slopes = md_tables(section(text, "## Scaling"))[0]
    assert {r["preset"] for r in slopes} == {"q", "ssq"}
    for name in ("scaling.png", "scaling_share_set.png"):
        assert (report.out / "figures" / name).read_bytes()[:4] == b"\x89PNG"


def test_budget_censored_runs_are_shown_where_they_stopped(tmp_path):
    """A run censored by the step budget (train.max_total_steps) before max_episodes is shown where it stopped."""
    runs = synthetic("table2", {"q": [300, 310, None, None], "sspfq": [50, 55, 60, 52]}, cap=400)
    runs.loc[runs["run_id"] == "table2-q-3", "metrics.n_episodes"] = 120.0
    table2 = section(build_report(runs, tmp_path / "r", bootstrap=200).path.read_text(), "## Table 2:")
    assert "2/4 converged; 2 censored at 120, 400" in table2


def test_summary_sd_is_the_sample_sd_worked_by_hand():
    """The paper's SD column: the sample standard deviation (n - 1). Episodes 10, 12, 14, 20: mean 14, squared
    deviations 16 + 4 + 0 + 36 = 56, SD sqrt(56 / 3) = 4.3205 (the population SD would be sqrt(14) = 3.7417);
    one converged run has no SD."""
    import numpy as np

    from qpp.report import stats

    s = stats.summarize([10, 12, 14, 20], censored=1, unknown=0, n_boot=10, gen=np.random.default_rng(0))
    assert (s.n, s.converged, s.mean, s.min, s.max, s.median) == (5, 4, 14.0, 10.0, 20.0, 13.0)
    assert s.sd == pytest.approx(math.sqrt(56 / 3), abs=1e-12)
    assert math.isnan(stats.summarize([7], 0, 0, 10, np.random.default_rng(0)).sd)
