"""A resumed sweep's finished jobs are skipped before launch (qpp.sweep.prefilter, qpp.tracking.finished_keys):
the same outcome, marker and summary.json as the job itself would give, one store query instead of a job each."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import all_runs, compose_config, run_pipeline, sweep_done
from qpp import tracking


def _finished_keys_both_ways(uri: str, experiment: str):
    """`finished_keys` as a sweep reads a SQLite store (sqlite3) and as it reads a server (the client)."""
    return tracking.finished_keys(uri, experiment), tracking.identity.finished_keys_of(tracking.client(uri), experiment)


def _run(c, experiment_id: str, key: str | None, status: str, start: int, metric: float | None = None) -> str:
    tags = {} if key is None else {"qpp.run_key": key}
    run = c.create_run(experiment_id, start_time=start, tags=tags, run_name=f"r{start}")
    if metric is not None:
        c.log_metric(run.info.run_id, "episodes_to_convergence", metric)
        c.log_metric(run.info.run_id, "reward/episode", 1.0)
    if status != "RUNNING":
        c.set_terminated(run.info.run_id, status)
    return run.info.run_id


def test_finished_keys_are_the_newest_finished_run_of_each_key_without_a_running_one(tmp_store):
    """Key a: two FINISHED runs, the newer one counts; b: FINISHED and RUNNING (a job must look: its owner may be
    gone); c: FAILED only; d: FINISHED but deleted; a run without a key is ignored. Both readers agree."""
    experiment_id = tracking.ensure_experiment(tmp_store, "e")
    c = tracking.client(tmp_store)
    keys = {k: k * 64 for k in "abcd"}
    _run(c, experiment_id, keys["a"], "FINISHED", 1000, 30.0)
    newer = _run(c, experiment_id, keys["a"], "FINISHED", 2000, 20.0)
    _run(c, experiment_id, keys["b"], "FINISHED", 1000, 5.0)
    _run(c, experiment_id, keys["b"], "RUNNING", 3000)
    _run(c, experiment_id, keys["c"], "FAILED", 1000)
    c.delete_run(_run(c, experiment_id, keys["d"], "FINISHED", 1000, 1.0))
    _run(c, experiment_id, None, "FINISHED", 1000, 1.0)
    for found in _finished_keys_both_ways(tmp_store, "e"):
        assert found is not None
        got_id, finished = found
        assert got_id == experiment_id
        assert set(finished) == {keys["a"]}
        run_id, name, metrics = finished[keys["a"]]
        assert (run_id, name) == (newer, "r2000")
        assert metrics == {"episodes_to_convergence": 20.0, "reward/episode": 1.0}
    assert tracking.finished_keys(tmp_store, "no such experiment") is None


def test_a_job_skipped_before_launch_has_the_outcome_its_job_would_have_given(tmp_store, tmp_path):
    """The outcome and summary.json of a job skipped before launch equal those of the job run again (the job
    path's SKIPPED), but for where its folder is; a job without a FINISHED run, or with rerun=true, is left to run."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from qpp.run import run_job
    from qpp.sweep import prefilter

    common = ["algorithm=q", "train.max_episodes=30", f"tracking.uri={tmp_store}"]
    run_job(compose_config([*common, "seed=1"]), output_dir=tmp_path / "first", show_progress=False)
    again = run_job(compose_config([*common, "seed=1"]), output_dir=tmp_path / "again", show_progress=False)
    assert again["status"] == "SKIPPED"
    sweep_dir = tmp_path / "sweep"
    jobs = [(5, ["seed=1"]), (6, ["seed=2"]), (7, ["seed=1", "rerun=true"])]
    prefilter.forget()
    note = prefilter.noter(5, basic=False)  # the batch's first job is number 5
    parser = OverridesParser.create()
    for idx, lines in jobs:  # the sweeper's check: each job's composed config, its hydra node included
        cfg = compose_config([*common, f"hydra.sweep.dir={sweep_dir}", *lines], return_hydra_config=True)
        note(idx - 5, parser.parse_overrides(lines), cfg)
    master = compose_config(common, return_hydra_config=True)
    done = prefilter.job_returns(master, jobs, sweep_dir)
    assert set(done) == {5}
    outcome = done[5].return_value
    folder = Path(outcome["output_dir"])
    assert folder.parent == sweep_dir and folder.name.startswith("5_q_")
    assert outcome["job"] == 5 and outcome["overrides"] == ["seed=1"] and done[5].overrides == ["seed=1"]
    strip = ("output_dir", "job", "overrides")
    assert {k: v for k, v in outcome.items() if k not in strip} == {k: v for k, v in again.items() if k not in strip}
    summary = json.loads((folder / "summary.json").read_text())
    expected = json.loads((tmp_path / "again" / "summary.json").read_text())
    assert {k: v for k, v in summary.items() if k != "output_dir"} == {k: v for k, v in expected.items()
                                                                        if k != "output_dir"}
    marker = json.loads((sweep_dir / ".qpp_jobs" / "5.json").read_text())
    assert marker["status"] == "SKIPPED" and marker["run_id"] == again["run_id"]
    assert prefilter.job_returns(master, [(5, ["seed=0"])], sweep_dir) == {}  # not the job the sweeper checked


@pytest.mark.parametrize("launcher", [[], ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]],
                         ids=["basic", "joblib"])
def test_a_resumed_sweep_skips_its_finished_jobs_before_launch_and_runs_the_rest(tmp_path, launcher):
    """Seeds 0 and 1 swept, then 0, 1 and 2: jobs 0 and 1 end SKIPPED without being launched (no Hydra files in
    their folders, their first sweep's run ids in their summary.json) and job 2 runs; one FINISHED run a key."""
    uri = f"sqlite:///{tmp_path}/s.db"
    common = ["-m", "algorithm=q", "train.max_episodes=30", f"tracking.uri={uri}", *launcher]
    first = run_pipeline([*common, "seed=0,1", f"hydra.sweep.dir={tmp_path}/one"], cwd=tmp_path)
    assert first.returncode == 0, first.stderr[-3000:]
    second = run_pipeline([*common, "seed=0,1,2", f"hydra.sweep.dir={tmp_path}/two"], cwd=tmp_path)
    assert second.returncode == 0, second.stderr[-3000:]
    assert "2 of 3 jobs have a FINISHED run of their run key: skipped before launch" in second.stderr
    assert sweep_done(second.stderr) == {"jobs": 3, "run": 1, "skipped": 2, "failed": 0}
    runs = all_runs(uri)
    assert sorted(r.data.tags["qpp.seed"] for r in runs) == ["0", "1", "2"]
    assert {r.info.status for r in runs} == {"FINISHED"}
    by_seed = {r.data.tags["qpp.seed"]: r.info.run_id for r in runs}
    folders = {p.name.split("_")[0]: p for p in (tmp_path / "two").iterdir() if p.is_dir() and p.name[0].isdigit()}
    for job, seed in (("0", "0"), ("1", "1")):
        summary = json.loads((folders[job] / "summary.json").read_text())
        assert summary["status"] == "SKIPPED" and summary["run_id"] == by_seed[seed]
        assert not (folders[job] / ".hydra").exists()
    assert (folders["2"] / ".hydra").is_dir()
    assert json.loads((folders["2"] / "summary.json").read_text())["status"] == "FINISHED"
