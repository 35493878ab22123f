"""Tuning the baselines: the search space of each preset, the censored-run penalty, every trial an MLflow run,
deterministic given the seed (resumed or not, serial or parallel), the tuned preset written and composable."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from conftest import CONF_DIR, all_runs, compose_config
from qpp.tune.protocol import PRESETS, Protocol, score
from qpp.tune.space import own_values, search_space

SPACES = {
    "q": ["alpha", "epsilon.initial"],
    "q_pathnum": ["alpha", "epsilon.initial", "epsilon.step_renew", "epsilon.n_min", "epsilon.n_max", "epsilon.f_e"],
    "sspfq": ["learning_rate.lambda_a", "epsilon.initial", "epsilon.step_renew", "epsilon.n_min", "epsilon.n_max",
              "epsilon.f_e"],
    "dyna_sspfq": ["learning_rate.lambda_a", "epsilon.initial", "epsilon.step_renew", "epsilon.n_min",
                   "epsilon.n_max", "epsilon.f_e", "dyna2.rollouts", "dyna2.depth"],
    "dynaq_classic": ["alpha", "epsilon.initial", "model.n"],
    "prioritized_sweeping": ["alpha", "epsilon.initial", "model.n"],
}
"""Each tuned preset's keys: its learning rate, its epsilon schedule's parameters, its planning effort."""


@pytest.mark.parametrize("preset", PRESETS)
def test_each_preset_tunes_its_learning_rate_epsilon_and_planning(preset):
    """The space follows the preset's switches (L's lambda_a instead of alpha, E's parameters, n or D's rollouts)."""
    assert [d.key for d in search_space(compose_config([f"algorithm={preset}"]).algorithm)] == SPACES[preset]


@pytest.mark.parametrize("preset", PRESETS)
def test_each_presets_own_values_lie_in_its_space(preset):
    """Trial 0 is the preset itself: its values are inside every range, and E's n_max can never fall below n_min."""
    algo = compose_config([f"algorithm={preset}"]).algorithm
    dims = search_space(algo)
    assert own_values(algo, dims) == {d.key: OmegaConf.select(algo, d.key) for d in dims}
    bounds = {d.key: (d.low, d.high) for d in dims}
    if "epsilon.n_min" in bounds:
        assert bounds["epsilon.n_min"][1] <= bounds["epsilon.n_max"][0]


def test_a_censored_run_counts_penalty_times_max_episodes():
    """Runs of 10 and 30 episodes and one censored, max_episodes 100, penalty 2: (10 + 30 + 200) / 3 = 80."""
    runs = [{"episodes": 10, "env_steps": 100, "updates": 300, "seconds": 1.0},
            {"episodes": 30, "env_steps": 200, "updates": 600, "seconds": 2.0},
            {"episodes": None, "env_steps": 900, "updates": 2700, "seconds": 6.0}]
    s = score(runs, max_episodes=100, penalty=2.0)
    assert (s.objective, s.converged, s.mean_converged, s.env_steps, s.updates, s.seconds) == \
        (80.0, 2, 20.0, 400.0, 1200.0, 3.0)


def test_the_protocol_digest_ignores_the_number_of_trials_only():
    """More trials go on from fewer (same digest); another seed, budget or penalty is another protocol."""
    base = Protocol("q")
    assert Protocol("q", trials=5).digest() == base.digest()
    for other in (Protocol("q", seeds=(1000,)), Protocol("q", budget=10), Protocol("q", penalty=3.0),
                  Protocol("q", sampler_seed=1), Protocol("dynaq_classic")):
        assert other.digest() != base.digest()


def tune_cli(*args: str) -> tuple[int, str, str]:
    """python -m pipelines.tune ARGS in this process: (exit status, stdout, stderr)."""
    import contextlib
    import io

    from pipelines import cli as shell
    from pipelines.tune import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = shell.run(lambda: main(list(args)), hydra_message=shell.plain_hydra_message)
    return code, out.getvalue(), err.getvalue()


def small(store: str, out: Path, trials: int, jobs: int = 1) -> list[str]:
    return ["--presets", "q", "--map", "empty-8-8", "--trials", str(trials), "--seeds", "2", "--budget", "200000",
            "--jobs", str(jobs), "--store", store, "--out", str(out)]


@pytest.fixture(scope="module")
def tuned_twice(tmp_path_factory):
    """q tuned on empty-8-8 for 3 trials at once (store a), and for 2 then 3 trials on 2 workers (store b:
    resumed)."""
    root = tmp_path_factory.mktemp("tune")
    stores = {name: f"sqlite:///{root / name / 'mlflow.db'}" for name in ("a", "b")}
    for name in stores:
        (root / name / "out").mkdir(parents=True)
    once = tune_cli(*small(stores["a"], root / "a" / "out", 3))
    first = tune_cli(*small(stores["b"], root / "b" / "out", 2, jobs=2))
    again = tune_cli(*small(stores["b"], root / "b" / "out", 3, jobs=2))
    return root, stores, once, first, again


def trial_values(store: str) -> list[tuple]:
    runs = [r for r in all_runs(store, "tune_q") if r.info.status == "FINISHED"]
    return sorted((int(r.data.params["tune.trial"]), r.data.params["algorithm.alpha"],
                   r.data.params["algorithm.epsilon.initial"], r.data.metrics["objective"]) for r in runs)


def test_every_trial_is_a_finished_mlflow_run_of_the_presets_experiment(tuned_twice):
    """3 trials: 3 FINISHED runs in tune_q with the protocol's tag, trial 0 the preset's own values."""
    root, stores, once, _, _ = tuned_twice
    assert once[0] == 0, once[2]
    values = trial_values(stores["a"])
    assert [v[0] for v in values] == [0, 1, 2] and values[0][1:3] == ("0.3", "1.0")
    runs = all_runs(stores["a"], "tune_q")
    dims = tuple(search_space(compose_config(["algorithm=q"]).algorithm))
    digest = Protocol("q", map="empty-8-8", seeds=(1000, 1001), budget=200000, dims=dims).digest()
    assert {r.data.tags["qpp.tune.protocol"] for r in runs} == {digest}


def test_a_resumed_parallel_tuning_equals_an_uninterrupted_serial_one(tuned_twice):
    """2 trials then 3 (resumed, 2 workers) give the same trials, objectives and tuned preset as 3 at once."""
    root, stores, once, first, again = tuned_twice
    assert first[0] == again[0] == 0
    assert "2 of 3 trials in the store" in again[2]
    assert trial_values(stores["b"]) == trial_values(stores["a"])
    assert (root / "b" / "out" / "tuned_q.yaml").read_text() == (root / "a" / "out" / "tuned_q.yaml").read_text()


def test_running_a_finished_tuning_again_runs_nothing(tuned_twice):
    """A third call with the same arguments finds every trial in the store and writes the same preset."""
    root, stores, once, _, _ = tuned_twice
    before = (root / "a" / "out" / "tuned_q.yaml").read_text()
    code, _, err = tune_cli(*small(stores["a"], root / "a" / "out", 3))
    assert code == 0 and "3 of 3 trials in the store" in err and "trial 1/3" not in err
    assert len(all_runs(stores["a"], "tune_q")) == 3 and (root / "a" / "out" / "tuned_q.yaml").read_text() == before


def test_the_tuned_preset_composes_as_the_best_trials_values(tuned_twice, tmp_path):
    """tuned_q.yaml, dropped into a copy of conf/, composes to q with the best trial's alpha and epsilon."""
    root, stores, _, _, _ = tuned_twice
    best = min(trial_values(stores["a"]), key=lambda v: (v[3], v[0]))
    conf = tmp_path / "conf"
    shutil.copytree(CONF_DIR, conf)
    shutil.copy(root / "a" / "out" / "tuned_q.yaml", conf / "algorithm")
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        algo = compose("config", overrides=["algorithm=tuned_q"]).algorithm
    assert algo.name == "tuned_q" and (repr(algo.alpha), repr(algo.epsilon.initial)) == best[1:3]
    text = (root / "a" / "out" / "tuned_q.yaml").read_text()
    assert text.startswith("# q tuned: the best of 3 Optuna trials on empty-8-8 (docs/fair-comparisons.md).\n")
    assert "# Tuned q: written by `python -m pipelines.tune --presets q`" in text and f"trial {best[0]}," in text


@pytest.mark.parametrize("args, says", [
    (["--presets", "nothing_such"], "--presets: no preset 'nothing_such'"),
    (["--seed-base", "7"], "must not overlap the evaluation seeds 0..49"),
    (["--trials", "0"], "--trials=0: must be >= 1"),
])
def test_a_bad_argument_is_one_error_line_and_exit_2_before_any_trial(args, says, tmp_path):
    """A mistake in the arguments: exit 2, one ``error:`` line naming it, no store written."""
    code, _, err = tune_cli(*args, "--store", f"sqlite:///{tmp_path / 'mlflow.db'}", "--out", str(tmp_path))
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: ") and says in lines[0]
    assert not (tmp_path / "mlflow.db").exists()


def test_the_tuned_experiment_sets_each_preset_beside_its_tuned_twin_on_two_maps_and_50_seeds():
    """experiment=tuned: the six presets and tuned_<preset> each, env1 and room-32-32-4, seeds 0..49 (1200 runs)."""
    from qpp.sweep import count_jobs

    cfg = compose_config(["experiment=tuned"], return_hydra_config=True)
    params = cfg.hydra.sweeper.params
    assert str(params.algorithm).split(",") == [x for p in PRESETS for x in (p, f"tuned_{p}")]
    assert str(params.map) == "env1,room-32-32-4" and str(params.seed) == "range(0,50)"
    assert count_jobs(cfg) == 1200


def test_a_tuned_preset_not_written_yet_is_one_line_naming_the_command_that_writes_it():
    """A tuned preset that no tuning wrote (tuned_x): Hydra's missing-config error becomes one line naming the
    pipelines.tune command that would write it."""
    from hydra.errors import MissingConfigException

    from pipelines import cli as shell

    with pytest.raises(MissingConfigException) as caught:
        compose_config(["algorithm=tuned_x"])
    text = shell.hydra_message(caught.value)
    assert "\n" not in text and text.endswith(
        "tuned_x is written by `python -m pipelines.tune --presets x` (make study-full runs it)")


def test_study_full_runs_the_study_then_the_tuning_then_transplant_and_tuned(monkeypatch, capsys):
    """reproduce --full: every experiment of --all, then pipelines.tune on the sweeps' store and workers, then FULL
    (the scaling studies, transplant and tuned); --all runs none of those."""
    from pipelines import reproduce

    calls: list[list[str]] = []
    monkeypatch.setattr(reproduce, "run", lambda cmd, **_: calls.append(cmd[1:]) or 0)
    assert reproduce.main(["--full", "--no-report", "--jobs", "2", "tracking.uri=sqlite:////x/mlflow.db"]) == 0
    stages = [c[3].removeprefix("experiment=") if c[1] == "pipelines.train" else c[1] for c in calls]
    present = [e for e in reproduce.STUDY if (CONF_DIR / "experiment" / f"{e}.yaml").is_file()]
    assert stages == [*present, "pipelines.tune", *reproduce.FULL]
    assert reproduce.FULL[-2:] == ["transplant", "tuned"] and "scaling" in reproduce.FULL
    assert calls[len(present)] == ["-m", "pipelines.tune", "--jobs", "2", "--store", "sqlite:////x/mlflow.db"]
    calls.clear()
    assert reproduce.main(["--all", "--no-report"]) == 0
    assert [c[3].removeprefix("experiment=") for c in calls] == present
