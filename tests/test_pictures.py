"""A run's pictures: the first seed of each variant and map draws them (qpp/sweep/first_seeds.py,
qpp/run/artifacts.py), and ``python -m pipelines.show RUN_ID`` draws them for any other run (qpp/run/pictures.py)."""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import pytest  # noqa: E402
from hypothesis import given, strategies as st  # noqa: E402

from conftest import compose_config, run_pipeline  # noqa: E402
from qpp import tracking  # noqa: E402
from qpp.sweep.first_seeds import first_seed_jobs, is_first, record  # noqa: E402

PICTURES = {"path.png", "q_values.png"}


def _names(uri: str, run_id: str) -> set[str]:
    return {a.path for a in tracking.client(uri).list_artifacts(run_id)}


def test_the_first_seed_job_of_each_variant_and_map_is_the_lowest_seed():
    jobs = [["algorithm=q", "seed=3"], ["algorithm=q", "seed=1"], ["algorithm=sspfq", "seed=3"],
            ["algorithm=sspfq", "seed=1"], ["algorithm=q", "map=env2", "seed=2"], ["algorithm=q", "seed=10"]]
    assert first_seed_jobs(jobs) == [1, 3, 4]
    assert first_seed_jobs([["algorithm=q"], ["algorithm=q"], ["algorithm=sspfq"]]) == [0, 2]  # no seed: the first


@given(st.lists(st.tuples(st.sampled_from(["q", "sspfq", "dyna_q"]), st.sampled_from(["env1", "env2"]),
                          st.integers(0, 60)), min_size=1, max_size=40))
def test_first_seed_jobs_are_one_a_group_and_none_has_a_lower_seed(jobs):
    """Property: exactly one job per (preset, map), and its seed is the group's lowest."""
    overrides = [[f"algorithm={a}", f"map={m}", f"seed={s}"] for a, m, s in jobs]
    firsts = first_seed_jobs(overrides)
    groups = {(a, m) for a, m, _ in jobs}
    assert sorted({(jobs[i][0], jobs[i][1]) for i in firsts}) == sorted(groups) and len(firsts) == len(groups)
    for i in firsts:
        assert jobs[i][2] == min(s for a, m, s in jobs if (a, m) == jobs[i][:2])


def test_a_recorded_sweep_tells_each_job_whether_it_draws(tmp_path):
    record(tmp_path, [["seed=1"], ["seed=0"]])
    assert (is_first(tmp_path, 1), is_first(tmp_path, 0)) == (True, False)
    assert not is_first(tmp_path / "elsewhere", 0)  # a sweep that recorded nothing (another sweeper): no pictures


def test_a_single_run_draws_its_pictures_and_figures_none_does_not(tmp_store, tmp_path):
    from qpp.run import run_job

    for seed, extra in ((5, []), (6, ["tracking.figures=none"])):
        cfg = compose_config(["algorithm=q", f"seed={seed}", f"tracking.uri={tmp_store}", *extra])
        outcome = run_job(cfg, output_dir=tmp_path / str(seed))
        assert (PICTURES <= _names(tmp_store, outcome["run_id"])) == (seed == 5), seed


def test_a_sweep_draws_the_pictures_of_its_lowest_seed_only(tmp_path):
    """``-m algorithm=q seed=2,1`` (in-process jobs): seed 1 draws path.png and q_values.png, seed 2 does not."""
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    proc = run_pipeline(["-m", "algorithm=q", "seed=2,1", "train.max_episodes=60", f"tracking.uri={uri}",
                         f"hydra.sweep.dir={tmp_path / 'sw'}"], cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    c = tracking.client(uri)
    runs = c.search_runs([c.get_experiment_by_name("default").experiment_id])
    drawn = {r.data.tags["qpp.seed"]: PICTURES <= _names(uri, r.info.run_id) for r in runs}
    assert drawn == {"1": True, "2": False}


@pytest.fixture
def plain_run(tmp_store, tmp_path):
    """A FINISHED q run without pictures (tracking.figures=none): (store, run id, its logged metrics)."""
    from qpp.run import run_job

    cfg = compose_config(["algorithm=q", "seed=3", f"tracking.uri={tmp_store}", "tracking.figures=none"])
    outcome = run_job(cfg, output_dir=tmp_path / "job")
    return tmp_store, outcome["run_id"], tracking.client(tmp_store).get_run(outcome["run_id"]).data.metrics


def test_show_draws_and_logs_the_pictures_of_a_run(plain_run, capsys):
    from pipelines import show as show_cli

    uri, run_id, _ = plain_run
    assert not PICTURES & _names(uri, run_id)
    assert show_cli.main([run_id, "--store", uri]) == 0
    assert PICTURES <= _names(uri, run_id)
    assert capsys.readouterr().out.strip() == f"path.png, q_values.png logged to run {run_id} (q-env1-s3)"


def test_the_path_show_follows_is_the_runs_own_greedy_path(plain_run):
    """The greedy path of the stored Q table has the run's logged path steps and reaches the goal as it did."""
    from omegaconf import OmegaConf

    from qpp.maps import load_map
    from qpp.run.pictures import greedy_cells

    uri, run_id, metrics = plain_run
    c = tracking.client(uri)
    import numpy as np

    folder = c.download_artifacts(run_id, "")
    cfg = OmegaConf.load(os.path.join(folder, "config.yaml"))
    cells, reached = greedy_cells(load_map(cfg.map), cfg.algorithm, np.load(os.path.join(folder, "q_table.npy"), allow_pickle=False))
    assert reached and len(cells) - 1 == metrics["path_steps"] and cells[0] == (0, 0) and cells[-1] == (19, 19)


@pytest.mark.parametrize("case", ["unknown run", "no q table", "no store", "server down"])
def test_show_errors_are_one_line_and_exit_2(case, tmp_store, tmp_path, capsys):
    from conftest import free_port
    from pipelines import show as show_cli

    uri, run_id, expected = tmp_store, "0123456789abcdef0123456789abcdef", "error: no run 0123456789abcdef"
    if case == "no q table":
        eid = tracking.ensure_experiment(tmp_store, "default")
        run_id = tracking.client(tmp_store).create_run(eid, run_name="q-env1-s0").info.run_id
        expected = f"error: run {run_id} (q-env1-s0, RUNNING) has no q_table.npy artifact"
    elif case == "no store":
        uri, expected = f"sqlite:///{tmp_path / 'none.db'}", "error: no tracking store at "
    elif case == "server down":
        uri, expected = f"http://127.0.0.1:{free_port()}", "error: cannot reach the MLflow tracking server at "
    assert show_cli.main([run_id, "--store", uri]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(expected), err
