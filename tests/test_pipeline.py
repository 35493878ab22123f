"""The training pipeline: configs compose, one run = one MLflow run, sweeps that lose nothing, bad input.

Sweeps run as the user runs them (``python -m pipelines.train -m ...`` in a subprocess) into a temporary
SQLite store; single runs are also tested in-process through `run_job`.
"""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from conftest import (CONF_DIR, all_runs, artifact_dir, by_preset, compose_config, free_port, run_pipeline,
                      start_mlflow_server, stop_mlflow_server, sweep_done)
from qpp import tracking
from qpp.config import check_ranges
from qpp.learn import RECORD_FIELDS
from qpp.maps import MapError, load_map

PRESETS = sorted(p.stem for p in (CONF_DIR / "algorithm").glob("*.yaml"))
MAPS = sorted(p.stem for p in (CONF_DIR / "map").glob("*.yaml"))
EXPERIMENTS = sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml"))
LADDER = sorted(p.stem for p in (CONF_DIR / "ablation").glob("ladder_*.yaml"))
LOO = sorted(p.stem for p in (CONF_DIR / "ablation").glob("loo_*.yaml"))

DECLARED_SWEEPS = {
    "table1": {"algorithm": ["q", "q_pathnum"], "map": ["env1"], "seed": list(range(50))},
    "table2": {"algorithm": ["q", "sspfq"], "map": ["env1"], "seed": list(range(50))},
    "table3": {"algorithm": ["sspfq", "dyna_sspfq"], "map": ["env1"], "seed": list(range(50))},
    "table4": {"algorithm": ["q", "dyna_q"], "map": ["env2"], "seed": list(range(50))},
    "ablation_ladder": {"algorithm": ["q"], "ablation": LADDER, "map": ["env1", "room-32-32-4"],
                        "seed": list(range(50))},
    "ablation_loo": {"algorithm": ["dyna_sspfq"], "ablation": LOO, "map": ["env1", "room-32-32-4"],
                     "seed": list(range(50))},

    "readings": {"algorithm": ["q_pathnum", "sspfq", "dyna_sspfq"],
                 "reading": ["mid_inverse", "count_episodes", "apf_successor", "gamma_unclipped", "dyna_1x5",
                             "dyna_5x20"], "map": ["env1"], "seed": list(range(50))},
    "baselines": {"algorithm": ["q", "dyna_sspfq", "dynaq_classic", "prioritized_sweeping", "watkins_q_lambda"],
                  "map": ["env1"], "seed": list(range(50))},
}
"""What each experiment must sweep (docs/readings.md §6 and the issue), as the lists Hydra expands."""

from qpp.tracking.schema import ALWAYS_LOGGED  # noqa: E402

SERIES = ("steps", "return", "epsilon", "learning_rate", "q_updates", "planning_updates", "greedy_path_length",
          "share_set_size", "share_set_length", "subtargets")
CRITERIA_SUFFIXES = ("", "_length", "_identical", "_optimal")
"""episodes_to_convergence<suffix> and converged<suffix>: the configured criterion's, then each criterion's."""
SUMMARY = (*(f"{m}{c}" for c in CRITERIA_SUFFIXES for m in ("episodes_to_convergence", "converged")), "path_length", "path_steps", "optimal_length", "path_optimal",
           "path_over_optimal", "train_seconds", "env_steps", "q_updates", "planning_updates", "n_episodes",
           "share_set_size", "share_set_length", "n_subtargets", "free_cells")
ARTIFACTS = {"config.yaml", "command.txt", "episodes.csv.gz", "q_table.npy"}
"""A run's artifacts without pictures (a later seed of a sweep, tracking.figures=none)."""
PICTURES = {"path.png", "q_values.png"}
"""What the first seed of each variant and map adds by default (tracking.figures=first), and tracking.figures=all."""


def episodes_text(folder: Path, name: str = "episodes.csv.gz") -> str:
    """The text of a run's gzip-compressed episode records."""
    import gzip

    return gzip.decompress((folder / name).read_bytes()).decode()


# --------------------------------------------------------------------------------------------------
# helpers


def summaries(runs) -> dict:
    """run key -> summary metrics without the wall time (the comparable part of a run)."""
    return {r.data.tags["qpp.run_key"]: {k: v for k, v in r.data.metrics.items() if k != "train_seconds"}
            for r in runs}


TINY = ["experiment=table2", "seed=0", "train.max_episodes=120"]
"""A two-job sweep: table2's presets (q, sspfq), its seeds replaced by seed=0, 120 episodes at most."""


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory):
    """The TINY sweep run once into a fresh store: (uri, sweep dir, completed process, work dir)."""
    work = tmp_path_factory.mktemp("tiny")
    uri = f"sqlite:///{work}/store/mlflow.db"
    sweep_dir = work / "sweep"
    proc = run_pipeline(["-m", *TINY, f"tracking.uri={uri}", f"hydra.sweep.dir={sweep_dir}"], cwd=work)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return uri, sweep_dir, proc, work


# --------------------------------------------------------------------------------------------------
# configs (compose API)


@pytest.mark.parametrize("preset", PRESETS)
def test_every_preset_composes_and_validates(preset):
    """Each conf/algorithm preset composes into the typed schema, passes the range checks and keeps its name."""
    cfg = compose_config([f"algorithm={preset}"])
    check_ranges(cfg.algorithm, cfg.train, cfg.convergence)
    assert cfg.algorithm.name == preset


@pytest.mark.parametrize("name", MAPS)
def test_every_map_composes_and_loads(name):
    """Each conf/map composes and loads as a Grid; the generic movingai one demands its file (MapError)."""
    cfg = compose_config([f"map={name}"])
    if name in ("movingai", "movingai_dir"):
        with pytest.raises(MapError):
            load_map(cfg.map)
        return
    grid = load_map(cfg.map)
    assert grid.n_free > 1
    if name not in ("random", "generated") and cfg.map.get("kind") is None:  # generated maps: named by family
        assert grid.name == name or grid.name.startswith(f"{name}-")  # a scenario or perturbation adds a suffix


def declared_sweep(cfg) -> dict:
    """hydra.sweeper.params of a composed config, expanded as Hydra's basic sweeper expands them."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    params = dict(cfg.hydra.sweeper.params or {})
    parsed = OverridesParser.create().parse_overrides([f"{k}={v}" for k, v in params.items()])
    return {o.get_key_element(): [yaml.safe_load(v) if o.get_key_element() == "seed" else v
                                  for v in o.sweep_string_iterator()] if o.is_sweep_override()
            else [o.get_value_element_as_str()] for o in parsed}


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_experiment_composes_validates_and_declares_its_sweep(name):
    """Each experiment composes, its first job validates, and hydra.sweeper.params is the declared sweep."""
    from qpp.run import prepare

    cfg = compose_config([f"experiment={name}"], return_hydra_config=True)
    assert cfg.experiment.name == name
    assert cfg.hydra.callbacks.qpp._target_ == "qpp.sweep.SweepCallback"
    swept = declared_sweep(cfg)
    assert ("seed" in swept or "map.seed" in swept) and "algorithm" in swept  # generalisation: map seeds, one run seed
    if name in DECLARED_SWEEPS:
        assert swept == DECLARED_SWEEPS[name]
    first_job = compose_config([f"experiment={name}", *(f"{k}={v[0]}" for k, v in swept.items())])
    plan = prepare(first_job)
    if "map" in swept and first_job.map.get("kind") is None:  # a generated map is named by its family
        assert plan.grid.meta.get("family", plan.grid.name) == swept["map"][0]  # a scenario adds -scen<i>


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_file_starts_with_package_description_then_its_command(name):
    """Each experiment file is `# @package _global_`, its one-line description (what `pipelines.list` shows), then
    the command that runs it."""
    lines = (CONF_DIR / "experiment" / f"{name}.yaml").read_text().splitlines()
    assert lines[0] == "# @package _global_"
    assert lines[1].startswith("# ") and not lines[1].startswith("# python") and len(lines[1]) <= 120
    assert lines[2] == f"# python -m pipelines.train -m experiment={name}"


def test_sweep_sizes_count_config_and_command_line():
    """The sweep sizes: 100 runs per paper table, 1100 ladder and 1000 leave-one-out (50 seeds on two maps), 900
    readings, 250 baselines."""
    from qpp.sweep import count_jobs

    sizes = {n: count_jobs(compose_config([f"experiment={n}"], return_hydra_config=True)) for n in DECLARED_SWEEPS}
    assert sizes == {"table1": 100, "table2": 100, "table3": 100, "table4": 100, "ablation_ladder": 1100,
                     "ablation_loo": 1000, "readings": 900, "baselines": 250}


def test_table4_transfers_from_env1_to_env2():
    """table4's runs train on env2 after the source map env1, of the same size (its Q table carries over)."""
    cfg = compose_config(["experiment=table4"])
    assert cfg.map.name == "env2" and cfg.experiment.transfer.source.name == "env1"
    source, target = load_map(cfg.experiment.transfer.source), load_map(cfg.map)
    assert source.blocked.shape == target.blocked.shape and (source.blocked != target.blocked).any()


def test_run_key_ignores_where_a_run_is_logged():
    """Two configs that differ only in tracking and rerun have one run key; another seed has another."""
    a = compose_config(["seed=1", "tracking.uri=sqlite:///a.db"])
    b = compose_config(["seed=1", "tracking.uri=http://x:1", "rerun=true"])
    c = compose_config(["seed=2"])
    assert tracking.run_key(a) == tracking.run_key(b) != tracking.run_key(c)


# --------------------------------------------------------------------------------------------------
# one run, in process


def test_run_job_logs_one_finished_run_and_job_files(compose, tmp_store, tmp_path):
    """run_job trains, logs one FINISHED run and writes summary.json and episodes.csv in the job folder."""
    from qpp.run import run_job

    cfg = compose(["algorithm=q", "seed=4", f"tracking.uri={tmp_store}"])
    outcome = run_job(cfg, output_dir=tmp_path / "job", show_progress=False)
    runs = all_runs(tmp_store)
    assert [r.info.status for r in runs] == ["FINISHED"] and outcome["run_id"] == runs[0].info.run_id
    summary = json.loads((tmp_path / "job" / "summary.json").read_text())
    assert summary["status"] == "FINISHED" and summary["run_id"] == outcome["run_id"]
    assert summary["converged"] == 1 and summary["episodes_to_convergence"] == runs[0].data.metrics[
        "episodes_to_convergence"]
    rows = list(csv.DictReader(io.StringIO((tmp_path / "job" / "episodes.csv").read_text())))
    assert len(rows) == summary["n_episodes"]
    assert runs[0].data.tags["mlflow.runName"] == "q-env1-s4" and runs[0].info.experiment_id == outcome[
        "experiment_id"]


def test_first_run_of_a_process_freezes_the_heap_once(compose, tmp_store, tmp_path, monkeypatch):
    """After the first run the imported libraries' objects are frozen (the cyclic collector skips them);
    later runs freeze nothing more, so no run's garbage is kept."""
    import gc

    import qpp.run.job
    from qpp.run import run_job

    gc.unfreeze()
    monkeypatch.setattr(qpp.run.job, "_heap_frozen", False)
    run_job(compose(["seed=8", "train.max_episodes=20", f"tracking.uri={tmp_store}"]), show_progress=False)
    frozen = gc.get_freeze_count()
    assert frozen > 100_000  # Hydra, MLflow, SQLAlchemy, numba: hundreds of thousands of objects
    run_job(compose(["seed=9", "train.max_episodes=20", f"tracking.uri={tmp_store}"]), show_progress=False)
    assert gc.get_freeze_count() <= frozen  # frozen objects still die by reference count


def test_second_run_skips_and_rerun_supersedes(compose, tmp_store, tmp_path):
    """The same config again logs nothing (SKIPPED); rerun=true logs a new run and tags the old superseded."""
    from qpp.run import run_job

    overrides = ["algorithm=q", "seed=5", "train.max_episodes=30", f"tracking.uri={tmp_store}"]
    first = run_job(compose(overrides), output_dir=tmp_path / "a", show_progress=False)
    second = run_job(compose(overrides), output_dir=tmp_path / "b", show_progress=False)
    assert second["status"] == "SKIPPED" and second["run_id"] == first["run_id"]
    assert len(all_runs(tmp_store)) == 1
    third = run_job(compose([*overrides, "rerun=true"]), output_dir=tmp_path / "c", show_progress=False)
    runs = {r.info.run_id: r for r in all_runs(tmp_store)}
    assert third["status"] == "FINISHED" and len(runs) == 2
    assert runs[first["run_id"]].data.tags["qpp.superseded_by"] == third["run_id"]


def test_failing_run_ends_failed_with_its_error(compose, tmp_store, tmp_path, monkeypatch):
    """An exception during training ends the run FAILED with the error as tag qpp.error, and is re-raised."""
    import qpp.learn
    from qpp.run import run_job

    def boom(*args, **kwargs):
        raise RuntimeError("kernel exploded")

    monkeypatch.setattr(qpp.learn, "train", boom)
    with pytest.raises(RuntimeError, match="kernel exploded"):
        run_job(compose(["seed=6", f"tracking.uri={tmp_store}"]), output_dir=tmp_path, show_progress=False)
    (run,) = all_runs(tmp_store)
    assert run.info.status == "FAILED" and run.data.tags["qpp.error"] == "RuntimeError: kernel exploded"
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "FAILED"


def test_interrupted_run_ends_killed(compose, tmp_store, tmp_path, monkeypatch):
    """Ctrl-C during training ends the run KILLED (never RUNNING or FINISHED), tagged qpp.error."""
    import qpp.learn
    from qpp.run import run_job

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(qpp.learn, "train", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_job(compose(["seed=7", f"tracking.uri={tmp_store}"]), output_dir=tmp_path, show_progress=False)
    (run,) = all_runs(tmp_store)
    assert run.info.status == "KILLED" and "interrupted" in run.data.tags["qpp.error"]


def test_restart_marks_a_leftover_running_run_killed(compose, tmp_store, tmp_path):
    """A RUNNING run left with the same run key (a killed sweep) is marked KILLED when the key starts again."""
    from qpp.run import run_job

    cfg = compose(["seed=8", "train.max_episodes=20", f"tracking.uri={tmp_store}"])
    eid = tracking.ensure_experiment(tmp_store, "default")
    c = tracking.client(tmp_store)
    stale = c.create_run(eid, tags={"qpp.run_key": tracking.run_key(cfg)}).info.run_id
    outcome = run_job(cfg, output_dir=tmp_path, show_progress=False)
    status = {r.info.run_id: r.info.status for r in all_runs(tmp_store)}
    assert status == {stale: "KILLED", outcome["run_id"]: "FINISHED"}


def test_invalid_config_raises_before_any_run(compose, tmp_store, tmp_path):
    """A range error is a ConfigError raised before the store is touched: no run, no job files."""
    from qpp.run import run_job
    from qpp.config import ConfigError

    with pytest.raises(ConfigError, match="algorithm.gamma"):
        run_job(compose(["algorithm.gamma=2", f"tracking.uri={tmp_store}"]), output_dir=tmp_path / "j")
    assert all_runs(tmp_store) == [] and not (tmp_path / "j").exists()


def test_transfer_run_logs_both_phases_and_scores_the_second(compose, tmp_store, tmp_path):
    """table4: the run's episodes_to_convergence is env2's after env1's Q table; phase 1 is logged as source/."""
    from qpp.run import run_job
    from qpp.learn import train

    cfg = compose(["experiment=table4", "algorithm=q", "seed=1", f"tracking.uri={tmp_store}", "tracking.figures=all"])
    outcome = run_job(cfg, output_dir=tmp_path, show_progress=False)
    source = train(cfg.algorithm, load_map(cfg.experiment.transfer.source), 1, cfg.train,
                   {"patience": cfg.convergence.patience, "stop": True})
    target = train(cfg.algorithm, load_map(cfg.map), 1, cfg.train, cfg.convergence, init_q=source.q_table)
    (run,) = all_runs(tmp_store, "table4")
    m = run.data.metrics
    assert outcome["episodes_to_convergence"] == target.episodes_to_convergence == m["episodes_to_convergence"]
    assert m["source/n_episodes"] == source.n_episodes and m["n_episodes"] == target.n_episodes
    c = tracking.client(tmp_store)
    assert len(c.get_metric_history(run.info.run_id, "source/train/steps")) == source.n_episodes
    assert run.data.tags["qpp.source_map"] == "env1" and run.data.tags["qpp.map"] == "env2"
    q = np.load(artifact_dir(run) / "q_table.npy", allow_pickle=False)
    assert np.array_equal(q, target.q_table)
    assert {"source_episodes.csv.gz", "path.png", "source_path.png"} <= {p.name for p in artifact_dir(run).iterdir()}
    rows = list(csv.DictReader(io.StringIO(episodes_text(artifact_dir(run), "source_episodes.csv.gz"))))
    assert [int(r["steps"]) for r in rows] == source.episodes["steps"].tolist()


def test_save_path_png_leaves_the_matplotlib_backend_alone(tmp_path):
    """path.png is written with a private Agg canvas; pyplot's backend is not switched."""
    import matplotlib

    from qpp.maps import shortest_path
    from qpp.plots import save_path_png

    before = matplotlib.rcParams["backend"]
    grid = load_map(compose_config(["map=env1"]).map)
    plan = shortest_path(grid)
    out = save_path_png(tmp_path / "p.png", grid, list(plan.path), list(plan.path))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and matplotlib.rcParams["backend"] == before


def test_draw_grid_draws_each_path_with_its_label():
    """draw_grid puts one line per path on the given Axes, labelled with its name and step count."""
    from qpp.plots import draw_grid, new_figure

    grid = load_map(compose_config(["map=env1"]).map)
    _, ax = new_figure()
    draw_grid(ax, grid, {"a": [(0, 0), (0, 1), (1, 1)], "b": None})
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels == ["a (2 steps)"]
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["a (2 steps)", "b (none)"]


# --------------------------------------------------------------------------------------------------
# a tiny multirun, checked run by run


def test_tiny_sweep_makes_one_finished_run_per_job(tiny_sweep):
    """`-m experiment=table2 seed=0` replaces the declared 50 seeds: exactly two FINISHED runs, q and sspfq."""
    uri, _, proc, _ = tiny_sweep
    runs = all_runs(uri, "table2")
    assert sorted(r.data.tags["qpp.preset"] for r in runs) == ["q", "sspfq"]
    assert {r.info.status for r in runs} == {"FINISHED"} and {r.data.tags["qpp.seed"] for r in runs} == {"0"}
    assert sweep_done(proc.stderr).items() >= {"run": 2, "skipped": 0, "failed": 0}.items()


def test_tiny_sweep_params_and_tags(tiny_sweep):
    """Params are the flattened config; tags name preset, map, experiment, seed, commit and the run key."""
    uri, _, _, _ = tiny_sweep
    for preset, run in by_preset(all_runs(uri, "table2")).items():
        p, t = run.data.params, run.data.tags
        assert (p["algorithm.name"], p["map.name"], p["seed"], p["train.max_episodes"]) == (preset, "env1", "0", "120")
        assert p["experiment.name"] == "table2" and p["map.layout"].startswith("sha256:")
        assert p["algorithm.alpha"] == "0.3" and p["convergence.patience"] == "10"
        assert (t["qpp.preset"], t["qpp.map"], t["qpp.experiment"], t["qpp.seed"]) == (preset, "env1", "table2", "0")
        assert t["qpp.variant_label"] == f"{preset}[train.max_episodes=120]"  # the sweep's override of table2
        assert t["mlflow.runName"] == f"{preset}[train.max_episodes=120]-env1-s0" and t["qpp.git_commit"]
        expected = compose_config(["experiment=table2", f"algorithm={preset}", "map=env1", "seed=0",
                                   "train.max_episodes=120"])
        assert t["qpp.run_key"] == tracking.run_key(expected)


def test_tiny_sweep_series_are_steps_and_greedy_path_ends(tiny_sweep):
    """By default (tracking.series=charted) a run's only series are train/steps, one value per episode, step =
    episode, and train/greedy_path_length at the ends of its stretches of equal values: carried forward it is
    the episode records' column again (NaN episodes included, as the stretches between its logged values)."""
    uri, _, _, _ = tiny_sweep
    c = tracking.client(uri)
    for run in all_runs(uri, "table2"):
        rows = list(csv.DictReader(io.StringIO(episodes_text(artifact_dir(run)))))
        assert {k for k in run.data.metrics if "/" in k} <= {"train/steps", "train/greedy_path_length"}
        steps = sorted(c.get_metric_history(run.info.run_id, "train/steps"), key=lambda m: m.step)
        assert [(m.step, m.value) for m in steps] == [(int(r["episode"]), float(r["steps"])) for r in rows]
        greedy = {m.step: m.value for m in c.get_metric_history(run.info.run_id, "train/greedy_path_length")}
        column = [float(r["greedy_path_length"]) if r["greedy_path_length"] else None for r in rows]
        assert len(greedy) < len(rows) and all(column[e - 1] == v for e, v in greedy.items())
        last = None
        for e, value in enumerate(column, start=1):  # a value missing from the series repeats its neighbours
            if e in greedy:
                last = greedy[e]
            elif value is not None:
                assert value == last and e + 1 <= len(column) and column[e] == value, e


def test_series_all_logs_every_record_and_figures_all_draws_the_path(compose, tmp_store, tmp_path):
    """tracking.series=all logs every train/ series at every episode, as the episode records have them (a series
    zero throughout is left out unless always logged); tracking.figures=all adds path.png and q_values.png."""
    from qpp.run import run_job

    cfg = compose(["algorithm=sspfq", "seed=2", "train.max_episodes=40", f"tracking.uri={tmp_store}",
                   "tracking.series=all", "tracking.figures=all"])
    run_job(cfg, output_dir=tmp_path / "job", show_progress=False)
    (run,) = all_runs(tmp_store)
    c = tracking.client(tmp_store)
    folder = artifact_dir(run)
    assert {p.name for p in folder.iterdir()} == ARTIFACTS | {"path.png", "q_values.png"}
    assert (folder / "path.png").read_bytes()[:4] == b"\x89PNG"
    assert (folder / "q_values.png").read_bytes()[:4] == b"\x89PNG"
    rows = list(csv.DictReader(io.StringIO(episodes_text(folder))))
    assert episodes_text(folder) == (tmp_path / "job" / "episodes.csv").read_text()
    for name in SERIES:
        history = c.get_metric_history(run.info.run_id, f"train/{name}")
        if all(r[name] in ("0", "0.0") for r in rows) and name not in ALWAYS_LOGGED:
            assert history == [], name
            continue
        expected = [(int(r["episode"]), float(r[name])) for r in rows if r[name] != ""]
        assert sorted((m.step, m.value) for m in history) == expected, name


@given(st.lists(st.sampled_from([1.0, 2.0, 3.5, float("nan")]), max_size=40))
def test_run_ends_keep_what_rebuilds_the_series(values):
    """run_ends keeps the first and last entry of each stretch of equal values (NaN equal to NaN): carrying
    each kept value forward rebuilds the series, and no entry strictly inside a stretch is kept."""
    from qpp.run import run_ends

    keep = run_ends(values)
    assert len(keep) == len(values)
    rebuilt, last = [], None
    for v, k in zip(values, keep):
        last = v if k else last
        rebuilt.append(last)
    assert np.array_equal(np.array(rebuilt, dtype=float), np.array(values, dtype=float), equal_nan=True)
    same = [a == b or (a != a and b != b) for a, b in zip(values, values[1:])]
    for i in range(1, len(values) - 1):
        assert keep[i] == (not (same[i - 1] and same[i])), i
    if values:
        assert keep[0] and keep[-1]


def test_tiny_sweep_summary_metrics(tiny_sweep):
    """All summary metrics are logged, except e* when censored and path lengths when the goal is missed."""
    uri, sweep_dir, _, _ = tiny_sweep
    jobs = {j["run_id"]: j for j in (json.loads(p.read_text()) for p in sweep_dir.glob("*/summary.json"))}
    runs = by_preset(all_runs(uri, "table2"))
    assert runs["q"].data.metrics["converged"] == 0.0  # q needs a few hundred episodes on env1
    for run in runs.values():
        m, job = run.data.metrics, jobs[run.info.run_id]
        rows = list(csv.DictReader(io.StringIO(episodes_text(artifact_dir(run)))))
        reached = rows[-1]["greedy_path_length"] != ""  # the final greedy path is the last episode's
        expected = set(SUMMARY)
        for c in CRITERIA_SUFFIXES:
            if m[f"converged{c}"] == 0:
                expected.discard(f"episodes_to_convergence{c}")
        if not reached:
            expected -= {"path_length", "path_over_optimal"}
        logged = {k for k in m if not k.startswith("train/")}
        assert expected <= logged
        for c in CRITERIA_SUFFIXES:
            assert (f"episodes_to_convergence{c}" in logged) == (m[f"converged{c}"] == 1), c
        # the configured criterion (default length) is the headline
        assert m["converged"] == m["converged_length"]
        assert m.get("episodes_to_convergence") == m.get("episodes_to_convergence_length")
        assert logged == {k for k, v in job.items() if isinstance(v, (int, float)) and k not in ("job",)}
        if reached:
            assert m["path_length"] == float(rows[-1]["greedy_path_length"])
        assert m["optimal_length"] == 38 and m["n_episodes"] <= 120


def test_tiny_sweep_artifacts(tiny_sweep):
    """Each run has config, command, episodes.csv.gz (RECORD_FIELDS), a Q table loadable without pickle, and its
    pictures (seed 0 is the first seed of each variant: tracking.figures=first)."""
    uri, _, _, _ = tiny_sweep
    for run in all_runs(uri, "table2"):
        folder = artifact_dir(run)
        assert {p.name for p in folder.iterdir()} == ARTIFACTS | PICTURES
        q = np.load(folder / "q_table.npy", allow_pickle=False)
        assert q.shape == (400, 4) and q.dtype == np.float64
        rows = list(csv.reader(io.StringIO(episodes_text(folder))))
        assert tuple(rows[0]) == RECORD_FIELDS and len(rows) - 1 == run.data.metrics["n_episodes"]
        config = yaml.safe_load((folder / "config.yaml").read_text())
        assert config["seed"] == 0 and config["algorithm"]["name"] == run.data.tags["qpp.preset"]
        command = (folder / "command.txt").read_text()
        assert "-m experiment=table2 seed=0" in command and f"algorithm={run.data.tags['qpp.preset']}" in command


def test_tiny_sweep_job_folders(tiny_sweep):
    """Each Hydra job folder has summary.json (run id, status, metrics) and episodes.csv."""
    uri, sweep_dir, _, _ = tiny_sweep
    ids = {r.info.run_id: r for r in all_runs(uri, "table2")}
    found = sorted(sweep_dir.glob("*/summary.json"))
    assert len(found) == 2
    for path in found:
        summary = json.loads(path.read_text())
        assert summary["status"] == "FINISHED" and summary["run_id"] in ids
        assert summary["n_episodes"] == ids[summary["run_id"]].data.metrics["n_episodes"]
        assert (path.parent / "episodes.csv").is_file()


def test_tiny_sweep_hides_the_launcher_and_per_run_lines(tiny_sweep):
    """Without -v, Hydra's "Launching 2 jobs locally", its "#0 : ..." line per job and each job's INFO result line
    are not shown (the result line is in the job's log file); qpp's sweep line and its summary are."""
    _, sweep_dir, proc, _ = tiny_sweep
    out = proc.stdout + proc.stderr
    assert "Launching 2 jobs" not in out and "#0 : " not in out, out[-3000:]
    assert "qpp sweep: 2 jobs into MLflow experiment 'table2'" in proc.stderr
    assert "converged at episode" not in out and "[INFO]" not in out, out[-3000:]
    assert "qpp sweep done: 2 jobs: 2 run" in proc.stderr
    logs = "".join(p.read_text() for p in sweep_dir.glob("*/*.log"))
    assert "q[train.max_episodes=120]-env1-s0: converged at episode" in logs


def test_rerunning_the_sweep_skips_every_job(tiny_sweep):
    """The same sweep again logs nothing, launches no job (both are skipped before launch, `qpp.sweep.prefilter`)
    and says it skipped both (with -v: each run's line too)."""
    uri, _, _, work = tiny_sweep
    before = {r.info.run_id for r in all_runs(uri)}
    proc = run_pipeline(["-m", *TINY, f"tracking.uri={uri}", f"hydra.sweep.dir={work / 'again'}", "-v"], cwd=work)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert sweep_done(proc.stderr).items() >= {"run": 0, "skipped": 2}.items()
    assert "2 of 2 jobs have a FINISHED run of their run key: skipped before launch" in proc.stderr
    assert "Launching" not in proc.stdout + proc.stderr  # Hydra's launcher line (-v): no job was launched
    assert "-env1-s0: skipped, FINISHED run" in proc.stdout + proc.stderr  # -v: the per-run lines too
    assert {r.info.run_id for r in all_runs(uri)} == before


def test_joblib_sweep_equals_serial(tiny_sweep, tmp_path):
    """The same sweep on two joblib workers logs the same runs (run keys, summaries, series) as serially."""
    uri, _, _, _ = tiny_sweep
    par = f"sqlite:///{tmp_path}/par.db"
    proc = run_pipeline(["-m", *TINY, f"tracking.uri={par}", f"hydra.sweep.dir={tmp_path / 'sw'}",
                         "hydra/launcher=joblib", "hydra.launcher.n_jobs=2"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Joblib.Parallel(" not in proc.stdout + proc.stderr  # joblib's launcher line, shown with -v only
    serial, parallel = all_runs(uri, "table2"), all_runs(par, "table2")
    assert summaries(parallel) == summaries(serial)
    c_s, c_p = tracking.client(uri), tracking.client(par)
    for s, p in zip(sorted(serial, key=lambda r: r.data.tags["qpp.preset"]),
                    sorted(parallel, key=lambda r: r.data.tags["qpp.preset"])):
        hs = [(m.step, m.value) for m in c_s.get_metric_history(s.info.run_id, "train/steps")]
        hp = [(m.step, m.value) for m in c_p.get_metric_history(p.info.run_id, "train/steps")]
        assert sorted(hs) == sorted(hp)
        assert episodes_text(artifact_dir(s)) == episodes_text(artifact_dir(p))


# --------------------------------------------------------------------------------------------------
# checks, store and experiment: once per run

COUNTING = """
import atexit, collections, sys
import qpp.config, qpp.tracking, qpp.tracking.experiments
calls = collections.Counter()
def counted(name, real, inside=None):
    def wrapper(*a, **k):
        caller = sys._getframe(1).f_globals.get("__name__", "")
        if inside is None or caller.startswith(inside):
            calls[name] += 1
        return real(*a, **k)
    return wrapper
qpp.config.check_ranges = counted("check_ranges", qpp.config.check_ranges)
qpp.tracking.experiments._ensure = counted("ensure_experiment", qpp.tracking.experiments._ensure)
qpp.tracking.target = counted("resolve_uri", qpp.tracking.target, inside=("qpp.run", "qpp.sweep"))
qpp.tracking.resolve_uri = counted("resolve_uri", qpp.tracking.resolve_uri, inside=("qpp.run", "qpp.sweep"))
atexit.register(lambda: sys.stderr.write(f"calls: {dict(sorted(calls.items()))}\\n"))
from pipelines.train import cli
sys.exit(cli())
"""


def _calls(proc) -> dict:
    import ast

    (line,) = [line for line in proc.stderr.splitlines() if line.startswith("calls: ")]
    return ast.literal_eval(line.removeprefix("calls: "))


def test_a_run_is_checked_and_its_experiment_opened_once(tmp_path):
    """A single run: its ranges are checked once, its tracking URI resolved once and its experiment ensured once
    (the callback prepares the run before Hydra makes its folder; the job reuses that)."""
    proc = run_pipeline(["train.max_episodes=20", f"tracking.uri=sqlite:///{tmp_path}/s.db",
                         f"hydra.run.dir={tmp_path}/run"], cwd=tmp_path, code=COUNTING)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert _calls(proc) == {"check_ranges": 1, "ensure_experiment": 1, "resolve_uri": 1}


def test_each_job_of_a_sweep_is_checked_once(tmp_path):
    """A sweep of two jobs: qpp's sweeper checks each job once before the first starts, and the jobs do not check
    again; the sweep resolves its URI once, its check for finished jobs once more (`qpp.sweep.prefilter`, once a
    sweep), and each job once more for its run; the experiment is ensured once, its jobs in the same process reuse
    it (`qpp.tracking.open_experiment`; a worker process opens it once)."""
    proc = run_pipeline(["-m", *TINY, "train.max_episodes=20", f"tracking.uri=sqlite:///{tmp_path}/s.db",
                         f"hydra.sweep.dir={tmp_path}/sw"], cwd=tmp_path, code=COUNTING)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert _calls(proc) == {"check_ranges": 2, "ensure_experiment": 1, "resolve_uri": 4}


def test_importing_the_entry_points_registers_nothing():
    """`import pipelines.train` (and the other entry points) has no side effect: no config schema is registered
    with Hydra until the command runs."""
    code = ("import pipelines.train, pipelines.report, pipelines.reproduce, pipelines.ui, pipelines.pg_server\n"
            "from hydra.core.config_store import ConfigStore\n"
            "assert not {'base_config.yaml', 'algorithm', 'map'} & set(ConfigStore.instance().repo), "
            "sorted(ConfigStore.instance().repo)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]


# --------------------------------------------------------------------------------------------------
# sweeps that lose nothing


HOLD_SECOND_JOB = (
    "import os, pathlib, sys, time\n"
    "import qpp.learn as L\n"
    "real = L.train\n"
    "def train(algo, grid, seed, *a, **k):\n"
    "    if seed == 1:  # the second job, its run RUNNING in the store: say so and hold until killed\n"
    "        pathlib.Path(os.environ['QPP_TEST_HELD']).write_text(str(os.getpid()))\n"
    "        time.sleep(600)\n"
    "    return real(algo, grid, seed, *a, **k)\n"
    "L.train = train\n"
    "from pipelines.train import cli\n"
    "sys.exit(cli())\n")
"""`python -m pipelines.train` whose job of seed 1 writes the file $QPP_TEST_HELD as it starts training, then waits
(the test kills the sweep there; the 600 s are a safety net)."""


def test_killed_sweep_resumes_to_one_finished_run_per_job(tmp_path):
    """SIGKILL a sweep while its second job runs (held there until the kill), start it again: exactly one FINISHED
    run per job, none RUNNING, the killed one KILLED.

    The command line also replaces the experiment's declared map (env1) with env2, as Hydra users expect.
    """
    uri = f"sqlite:///{tmp_path}/s.db"
    args = ["-m", "experiment=table2", "algorithm=q", "seed=0,1,2", "map=env2", "train.max_episodes=30",
            "convergence.stop=false", f"tracking.uri={uri}"]
    held = tmp_path / "held"
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", "QPP_TEST_HELD": str(held)}
    for var in ("HYDRA_FULL_ERROR", "QPP_PROGRESS", "QPP_ARGV"):
        env.pop(var, None)
    log = tmp_path / "first.log"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-c", HOLD_SECOND_JOB, *args, f"hydra.sweep.dir={tmp_path / 'a'}"],
                                cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=err)
    try:
        deadline = time.monotonic() + 600  # a safety net: the loop waits for the held job's file
        while not held.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert held.exists(), "the second job never started training: " + log.read_text()[-3000:]
        runs = all_runs(uri, "table2")
        assert sorted(r.info.status for r in runs) == ["FINISHED", "RUNNING"]
        running = [r.info.run_id for r in runs if r.info.status == "RUNNING"]
    finally:
        proc.kill()
        proc.wait()
    again = run_pipeline([*args, f"hydra.sweep.dir={tmp_path / 'b'}"], cwd=tmp_path)
    assert again.returncode == 0, again.stderr[-3000:]
    assert sweep_done(again.stderr)["skipped"] == 1
    runs = all_runs(uri, "table2")
    finished = [r.data.tags["qpp.run_key"] for r in runs if r.info.status == "FINISHED"]
    assert len(finished) == 3 and len(set(finished)) == 3
    assert not [r for r in runs if r.info.status == "RUNNING"]
    assert {r.data.tags["qpp.map"] for r in runs} == {"env2"}
    assert [r.info.status for r in runs if r.info.run_id == running[0]] == ["KILLED"]


def test_failing_job_does_not_stop_the_sweep(tmp_path):
    """A job whose training raises ends FAILED; the other job still runs; the summary and exit status say so."""
    uri = f"sqlite:///{tmp_path}/s.db"
    code = ("import sys, qpp.learn as L\n"
            "real = L.train\n"
            "def train(algo, *a, **k):\n"
            "    if algo.name == 'q':\n"
            "        raise RuntimeError('injected failure')\n"
            "    return real(algo, *a, **k)\n"
            "L.train = train\n"
            "from pipelines.train import cli\n"
            "sys.exit(cli())\n")
    proc = run_pipeline(["-m", *TINY, f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path / 'sw'}"], cwd=tmp_path,
                        code=code)
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert sweep_done(proc.stderr).items() >= {"run": 1, "skipped": 0, "failed": 1}.items()
    runs = by_preset(all_runs(uri, "table2"))
    assert runs["q"].info.status == "FAILED" and runs["q"].data.tags["qpp.error"] == "RuntimeError: injected failure"
    assert runs["sspfq"].info.status == "FINISHED"


def test_sigterm_ends_the_run_killed(tmp_path):
    """SIGTERM during a run ends it KILLED (tagged qpp.error), and the process exits non-zero."""
    uri = f"sqlite:///{tmp_path}/s.db"
    tracking.ensure_experiment(uri, "default")  # so that polling the store never races its creation
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}
    env.pop("HYDRA_FULL_ERROR", None)
    proc = subprocess.Popen(
        [sys.executable, "-m", "pipelines.train", "algorithm=sspfq", "train.max_episodes=100000",
         "convergence.stop=false", f"tracking.uri={uri}", f"hydra.run.dir={tmp_path / 'run'}"],
        cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if any(r.info.status == "RUNNING" for r in all_runs(uri)):
            break
        time.sleep(0.2)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err[-2000:]
    (run,) = all_runs(uri)
    assert run.info.status == "KILLED" and run.data.tags["qpp.error"] == "interrupted (SIGTERM)"


# --------------------------------------------------------------------------------------------------
# bad input


@pytest.mark.parametrize("args", [
    ["algorithm=nope"],
    ["map=nope"],
    ["algorithm.alpha=5"],
    ["seed=abc"],
    ["seed=-1"],
    ["map=movingai"],
    ["map=movingai", "map.file=/nonexistent/x.map"],
    ["no_such_key=1"],
    ["+no_such_key=1"],
    ["+algorithm.alpah=0.5"],
    ["tracking.uri=http://127.0.0.1:9"],
], ids=lambda a: " ".join(a))
def test_bad_input_exits_2_with_one_line_and_no_run(args, tmp_path):
    """A user mistake prints one `error: ...` line on stderr, exits 2, and leaves no MLflow run."""
    uri = f"sqlite:///{tmp_path}/s.db"
    full = [*args] if any(a.startswith("tracking.uri") for a in args) else [*args, f"tracking.uri={uri}"]
    proc = run_pipeline(full, cwd=tmp_path, timeout=60)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr[-2000:]
    assert all_runs(uri) == []


def test_bad_value_in_a_sweep_exits_2_and_logs_nothing(tmp_path):
    """A range error in every job of a multirun: the sweep stops before its first job, no run, exit status 2."""
    uri = f"sqlite:///{tmp_path}/s.db"
    proc = run_pipeline(["-m", *TINY, "algorithm.alpha=7", f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path}/sw"],
                        cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-2000:]
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and errors[0].startswith("error: job 0 ") and "algorithm.alpha=7.0: must be in (0, 1]" \
        in errors[0], proc.stderr[-2000:]
    assert "qpp sweep done" not in proc.stderr
    assert all_runs(uri) == []


# --------------------------------------------------------------------------------------------------
# cluster paths (slow)


@pytest.mark.slow
def test_submitit_local_sweep(tmp_path):
    """hydra/launcher=submitit_local runs the jobs as separate processes into the store: two FINISHED runs."""
    uri = f"sqlite:///{tmp_path}/s.db"
    proc = run_pipeline(["-m", "experiment=table2", "seed=0", "train.max_episodes=30", f"tracking.uri={uri}",
                         f"hydra.sweep.dir={tmp_path / 'sw'}", "hydra/launcher=submitit_local"], cwd=tmp_path,
                        timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = all_runs(uri, "table2")
    assert sorted(r.data.tags["qpp.preset"] for r in runs) == ["q", "sspfq"]
    assert {r.info.status for r in runs} == {"FINISHED"}
    assert (tmp_path / "sw" / ".submitit").is_dir()


@pytest.mark.slow
def test_sweep_into_a_real_mlflow_server(tmp_path):
    """With tracking.uri=http://127.0.0.1:PORT a sweep logs its runs, artifacts included, to an mlflow server."""
    port = free_port()
    server = start_mlflow_server(tmp_path, port)
    uri = f"http://127.0.0.1:{port}"
    try:
        proc = run_pipeline(["-m", "experiment=table2", "seed=0", "train.max_episodes=30", f"tracking.uri={uri}",
                             f"hydra.sweep.dir={tmp_path / 'sw'}"], cwd=tmp_path, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        c = tracking.client(uri)
        exp = c.get_experiment_by_name("table2")
        runs = c.search_runs([exp.experiment_id])
        assert sorted(r.data.tags["qpp.preset"] for r in runs) == ["q", "sspfq"]
        assert {r.info.status for r in runs} == {"FINISHED"}
        assert {a.path for a in c.list_artifacts(runs[0].info.run_id)} == ARTIFACTS | PICTURES
        again = run_pipeline(["-m", "experiment=table2", "seed=0", "train.max_episodes=30", f"tracking.uri={uri}",
                              f"hydra.sweep.dir={tmp_path / 'sw2'}"], cwd=tmp_path, timeout=600)
        assert again.returncode == 0 and sweep_done(again.stderr).items() >= {"run": 0, "skipped": 2}.items()
    finally:
        stop_mlflow_server(server)


def test_an_interrupt_wrapped_by_a_kernel_call_is_still_an_interrupt():
    """SIGTERM inside a numba kernel surfaces as a SystemError whose context is Terminated: it counts as one."""
    from qpp.run import Terminated, interrupt_behind

    try:
        try:
            raise Terminated("signal 15")
        except Terminated:
            raise SystemError("CPUDispatcher(<function k>) returned a result with an exception set")
    except SystemError as wrapped:
        assert isinstance(interrupt_behind(wrapped), Terminated)
    assert interrupt_behind(RuntimeError("plain failure")) is None
    plain = KeyboardInterrupt()
    assert interrupt_behind(plain) is plain
