"""hydra/sweeper=qpp: Hydra's basic sweeper whose pre-launch check composes once per config-group choice.

Its check must refuse exactly the sweeps that Hydra's own check refuses, with the same exception and
message, while composing far fewer configs.
"""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from conftest import CONF_DIR, all_runs, run_pipeline

GOOD = [["algorithm=q", "seed=0"], ["algorithm=q", "seed=1"], ["algorithm=sspfq", "seed=0"],
        ["algorithm=sspfq", "seed=1"], ["algorithm=q", "seed=2"]]

BATCHES = {
    "good": GOOD,
    "bad seed in the last job": [*GOOD, ["algorithm=sspfq", "seed=abc"]],
    "unknown group option": [["algorithm=q"], ["algorithm=nope"]],
    "unknown key in the second job only": [["seed=1"], ["seed=1", "no_such_key=1"]],
    "bad type under a preset": [["algorithm=q", "algorithm.alpha=0.5"], ["algorithm=q", "algorithm.alpha=x"]],
    "good value under a preset": [["algorithm=q", "algorithm.alpha=0.5"], ["algorithm=q", "algorithm.alpha=0.25"]],
    "value overrides across maps": [["map=env2", "map.moves=8"], ["map=env1", "map.moves=4"]],
    "bad int under a map": [["map=env2", "map.moves=8"], ["map=env2", "map.moves=eight"]],
    "append, each job alone": [["+extra=1"], ["+extra=2"]],
    "append onto an existing key": [["seed=1"], ["+seed=2"]],
    "delete a key": [["seed=1"], ["~rerun"]],
    "dict value": [["train={max_episodes: 5}"], ["train={max_episodes: x}"]],
    "hydra key": [["seed=1"], ["hydra.job.name=x"], ["hydra.no_such=1"]],
    "experiment and map groups": [["experiment=table2", "map=env1"], ["experiment=table4", "map=env2"]],
}


@pytest.fixture(scope="module")
def hydra_loader():
    """Hydra's config loader and the master (sweep) config of qpp's config.yaml, as in a multirun."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from qpp.config import register_configs

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        master = compose("config", return_hydra_config=True)
        yield GlobalHydra.instance().config_loader(), master


def _outcome(check, batch):
    try:
        check(batch)
    except Exception as e:  # noqa: BLE001 - the outcome is what is compared
        return type(e).__name__, str(e)
    return None


def _counting(loader, calls):
    class Counting:
        def __getattr__(self, name):
            return getattr(loader, name)

        def load_sweep_config(self, **kwargs):
            calls.append(kwargs["sweep_overrides"])
            return loader.load_sweep_config(**kwargs)

    return Counting()


@pytest.mark.parametrize("name", list(BATCHES))
def test_qpp_check_refuses_what_hydras_refuses_with_the_same_error(hydra_loader, name):
    from hydra_plugins.qpp_sweeper._hydra_private import BasicSweeper
    from hydra_plugins.qpp_sweeper import validate_batch

    loader, master = hydra_loader
    batch = BATCHES[name]
    hydra_sweeper = SimpleNamespace(hydra_context=SimpleNamespace(config_loader=loader), config=master)
    theirs = _outcome(lambda b: BasicSweeper.validate_batch_is_legal(hydra_sweeper, b), batch)
    ours = _outcome(lambda b: validate_batch(loader, master, b), batch)
    assert ours == theirs
    if name in ("good", "bad seed in the last job"):
        assert (theirs is None) == (name == "good")
    if name.startswith("bad") or name in ("unknown group option", "unknown key in the second job only"):
        assert theirs is not None  # the cases meant to fail do fail


def test_jobs_sharing_their_groups_are_composed_once(hydra_loader):
    """Five jobs over two presets: two full composes (Hydra's check does five)."""
    from hydra_plugins.qpp_sweeper import validate_batch

    loader, master = hydra_loader
    calls: list = []
    validate_batch(_counting(loader, calls), master, GOOD)
    assert calls == [["algorithm=q", "seed=0"], ["algorithm=sspfq", "seed=0"]]
    calls.clear()
    validate_batch(_counting(loader, calls), master, BATCHES["append, each job alone"])
    assert len(calls) == 2  # '+key' jobs are composed in full


def test_sweep_with_a_bad_value_in_its_last_job_stops_before_any_job(tmp_path):
    """-m seed=0,1,abc: one error line naming the value, exit 2, no job folder and no run."""
    uri = f"sqlite:///{tmp_path}/s.db"
    proc = run_pipeline(["-m", "experiment=table2", "seed=0,1,abc", "train.max_episodes=20", f"tracking.uri={uri}",
                         f"hydra.sweep.dir={tmp_path}/sw"], cwd=tmp_path, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert lines[-1].startswith("error: ") and "seed=abc" in lines[-1], proc.stderr[-2000:]
    assert all_runs(uri) == []
    assert not [p for p in (tmp_path / "sw").glob("*") if p.is_dir() and not p.name.startswith(".")]


def test_sweeps_run_on_the_qpp_sweeper_and_on_hydras(tmp_path):
    """The default sweeper is qpp's; hydra/sweeper=basic still runs the same sweep (same two runs)."""
    for sweeper in ("qpp", "basic"):
        uri = f"sqlite:///{tmp_path}/{sweeper}.db"
        proc = run_pipeline(["-m", "experiment=table2", "seed=0", "train.max_episodes=20", f"tracking.uri={uri}",
                             f"hydra.sweep.dir={tmp_path}/{sweeper}", f"hydra/sweeper={sweeper}"], cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr[-2000:]
        multirun = (tmp_path / sweeper / "multirun.yaml").read_text()
        assert ("QppSweeper" in multirun) == (sweeper == "qpp")
        assert sorted(r.data.tags["qpp.preset"] for r in all_runs(uri)) == ["q", "sspfq"]


# --------------------------------------------------------------------------------------------------
# qpp's own checks on every job before the first


@pytest.mark.parametrize("typed", ["+algoritm.alpha=0.5", "algoritm.alpha=0.5", "+algorithm.alpah=0.5",
                                   "algorithm.alpah=0.5"])
def test_a_typo_in_a_key_is_one_line_with_the_schemas_key_and_no_run(typed, tmp_path):
    """With or without '+': exit 2, one line naming the typed key and suggesting `algorithm.alpha`, no run."""
    uri = f"sqlite:///{tmp_path}/s.db"
    proc = run_pipeline([typed, "train.max_episodes=5", f"tracking.uri={uri}", f"hydra.run.dir={tmp_path}/run"],
                        cwd=tmp_path, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr[-2000:]
    key = typed.lstrip("+").split("=")[0]
    assert lines == [f"error: config key {key}: not a config key; did you mean `algorithm.alpha`?"], proc.stderr
    assert all_runs(uri) == []


def test_unknown_key_message_suggests_the_closest_schema_key():
    from qpp.config import unknown_key_message

    assert unknown_key_message("algorithm.alpha") is None
    assert unknown_key_message("experiment.transfer.source.name") is None  # the experiment node is free
    assert unknown_key_message("map.random.size") is None  # under an Optional dataclass
    assert unknown_key_message("train.max_episode").endswith("did you mean `train.max_episodes`?")
    assert unknown_key_message("algoritm.epsilon.f_e").endswith("did you mean `algorithm.epsilon.f_e`?")
    assert "did you mean" not in unknown_key_message("zzz")


@pytest.mark.parametrize("batch, job, where", [
    ([["algorithm.alpha=0.25"], ["algorithm.alpha=7"]], 1, "algorithm.alpha=7.0: must be in (0, 1]"),
    ([["seed=0", "map.moves=4"], ["seed=0", "map.moves=5"]], 1, "map.moves: must be 4 or 8"),
    ([["algorithm=sspfq", "train.max_episodes=5"], ["algorithm=q", "train.max_episodes=0"]], 1,
     "train.max_episodes=0: must be in [1, 1_000_000]"),
    ([["seed=0"], ["seed=1", "+algorithm.alpah=0.5"]], 1, "did you mean `algorithm.alpha`?"),
    ([["map=env1"], ["map=movingai", "map.file=/nonexistent/x.map"]], 1, "/nonexistent/x.map"),
], ids=["range", "map moves", "train", "typo", "map file"])
def test_qpp_check_refuses_a_range_or_map_error_in_any_job(hydra_loader, batch, job, where):
    """Jobs Hydra's check lets through (types are right) but qpp's checks refuse: the error names the job."""
    from hydra_plugins.qpp_sweeper._hydra_private import BasicSweeper
    from hydra_plugins.qpp_sweeper import job_check, validate_batch

    from qpp.config import ConfigError
    from qpp.maps import MapError

    loader, master = hydra_loader
    hydra_sweeper = SimpleNamespace(hydra_context=SimpleNamespace(config_loader=loader), config=master)
    if "+" not in " ".join(batch[1][-1]):
        assert _outcome(lambda b: BasicSweeper.validate_batch_is_legal(hydra_sweeper, b), batch) is None
    validate_batch(loader, master, batch[:job], check=job_check())  # the good jobs pass
    with pytest.raises((ConfigError, MapError)) as e:
        validate_batch(loader, master, batch, check=job_check())
    assert str(e.value).startswith(f"job {job} (") and where in str(e.value)


def test_a_range_error_in_one_job_stops_the_sweep_before_the_first_job(tmp_path):
    """-m experiment=table1 seed=0 algorithm.alpha=0.25,7: exit 2, one error line naming job 1, no run at all."""
    uri = f"sqlite:///{tmp_path}/s.db"
    proc = run_pipeline(["-m", "experiment=table1", "seed=0", "algorithm.alpha=0.25,7", "train.max_episodes=20",
                         f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path}/sw"], cwd=tmp_path, timeout=180)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert lines[-1].startswith("error: job 1 (") and "algorithm.alpha=7.0: must be in (0, 1]" in lines[-1]
    assert sum(line.startswith("error:") for line in lines) == 1
    # table1 declares neither alpha: warned once, before any job, with the keys and where else to write
    warnings = [i for i, line in enumerate(lines) if line.startswith("warning: this sweep writes variants")]
    assert len(warnings) == 1 and "algorithm.alpha=0.25,7" in lines[warnings[0]], proc.stderr[-2000:]
    assert "tracking.experiment=table1_alpha" in lines[warnings[0]] and warnings[0] < len(lines) - 1
    assert all_runs(uri) == []
    assert not [p for p in (tmp_path / "sw").glob("*") if p.is_dir() and not p.name.startswith(".")]


LAUNCHED = [BATCHES[name] for name in ("good", "good value under a preset", "value overrides across maps",
                                       "append, each job alone", "delete a key", "experiment and map groups")] + [
    [["seed=1"], ["hydra.job.name=x"], ["seed=2"]], [["train={max_episodes: 5}"], ["train={max_episodes: 6}"]],
    [["experiment=table2", "algorithm=q", "seed=0", "train.max_episodes=50", "rerun=true"],
     ["experiment=table2", "algorithm=q", "seed=3", "train.max_episodes=70", "rerun=false"],
     ["experiment=table2", "algorithm=q", "seed=4", "train.max_episodes=70", "tracking.uri=null"],
     ["experiment=table2", "algorithm=sspfq", "seed=0", "train.max_episodes=50", "rerun=true"],
     ["ablation=ladder_03_LC", "seed=1", "algorithm.alpha=0.5"], ["ablation=ladder_03_LC", "seed=2", "algorithm.alpha=1"]],
]
"""Batches a launcher composes (those that pass the check), each job in turn in one process."""


@pytest.mark.parametrize("batch", LAUNCHED, ids=range(len(LAUNCHED)))
def test_caching_loader_composes_each_job_as_hydra_does(hydra_loader, batch):
    """CachingConfigLoader.load_sweep_config equals Hydra's full compose for every job (all of the config, the
    hydra node's overrides and override_dirname included), composing in full only the first job of each
    combination of config groups, and later jobs never see an earlier job's values or launcher edits."""
    from omegaconf import OmegaConf, open_dict

    from hydra_plugins import qpp_sweeper

    loader, master = hydra_loader
    qpp_sweeper._COMPOSED.clear()
    calls: list = []
    caching = qpp_sweeper.CachingConfigLoader(_counting(loader, calls))
    for overrides in batch * 2:  # twice: the second round comes from the cache
        ours = caching.load_sweep_config(master_config=master, sweep_overrides=list(overrides))
        theirs = loader.load_sweep_config(master_config=master, sweep_overrides=list(overrides))
        assert OmegaConf.to_container(ours) == OmegaConf.to_container(theirs), overrides
        task = [k for k in theirs if k != "hydra"]  # the hydra node resolves only once the launcher sets job.num
        assert OmegaConf.to_yaml(OmegaConf.masked_copy(ours, task), resolve=True) == OmegaConf.to_yaml(
            OmegaConf.masked_copy(theirs, task), resolve=True), overrides
        with open_dict(ours.hydra):
            ours.hydra.job.num, ours.seed = 999, 12345  # what a launcher or task may change must not leak
    dict_values = any("={" in o for job in batch for o in job)  # merged into the config: composed in full
    assert len(calls) == 2 * len(batch) if dict_values else len(calls) < 2 * len(batch)


def test_caching_loader_pickles_for_workers(hydra_loader):
    """The launcher's loader goes to joblib workers by pickle and still composes there."""
    import pickle

    from omegaconf import OmegaConf

    from hydra_plugins import qpp_sweeper

    loader, master = hydra_loader
    clone = pickle.loads(pickle.dumps(qpp_sweeper.CachingConfigLoader(loader)))
    cfg = clone.load_sweep_config(master_config=master, sweep_overrides=["algorithm=sspfq", "seed=7"])
    assert cfg.seed == 7 and cfg.algorithm.name == "sspfq"
    assert OmegaConf.to_container(cfg) == OmegaConf.to_container(
        loader.load_sweep_config(master_config=master, sweep_overrides=["algorithm=sspfq", "seed=7"]))


def test_hydra_private_internals_are_where_qpp_looks():
    """Every Hydra internal that qpp uses is where `_hydra_private` finds it (this fails when Hydra moves one;
    the sweeper would then fall back to composing every job in full), and no other module of the project
    imports Hydra's internals."""
    import re

    from hydra.plugins.sweeper import Sweeper

    from hydra_plugins.qpp_sweeper import _hydra_private as private

    assert private.apply_overrides is not None and private.overrides_dirname is not None
    assert issubclass(private.BasicSweeper, Sweeper)
    loader = private.config_loader(str(CONF_DIR))
    assert loader.repository.group_exists("algorithm")
    from hydra.core import utils

    assert callable(utils._save_config) and callable(utils._flush_loggers)  # qpp's launcher's run_job
    assert private.callbacks(None) is not None
    root = CONF_DIR.parent
    users = sorted(str(p.relative_to(root)) for d in ("qpp", "pipelines", "benchmarks", "tests")
                   for p in (root / d).rglob("*.py")
                   if re.search(r"^\s*(from|import) hydra\._internal", p.read_text(), re.M))
    assert users == ["pipelines/hydra_plugins/qpp_sweeper/_hydra_private.py"]


def test_without_hydras_override_code_every_job_is_composed_in_full(hydra_loader, monkeypatch):
    """The fallback of `_hydra_private`: with Hydra's override code gone, the check composes every job in full
    and still refuses exactly what Hydra refuses."""
    from hydra_plugins import qpp_sweeper
    from hydra_plugins.qpp_sweeper import validate_batch
    from hydra_plugins.qpp_sweeper._hydra_private import BasicSweeper

    monkeypatch.setattr(qpp_sweeper, "apply_overrides", None)
    loader, master = hydra_loader
    calls: list = []
    validate_batch(_counting(loader, calls), master, GOOD)
    assert calls == GOOD
    batch = BATCHES["bad type under a preset"]
    hydra_sweeper = SimpleNamespace(hydra_context=SimpleNamespace(config_loader=loader), config=master)
    theirs = _outcome(lambda b: BasicSweeper.validate_batch_is_legal(hydra_sweeper, b), batch)
    assert theirs is not None and _outcome(lambda b: validate_batch(loader, master, b), batch) == theirs
