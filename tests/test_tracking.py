"""qpp.tracking: store URIs, the experiment created once, run keys, params, batched series, stale runs."""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import pytest

from qpp import tracking
from qpp.tracking import _mlflow


def test_default_store_is_the_one_the_entry_point_gives(tmp_path, monkeypatch):
    """With no tracking.uri the store is the entry point's default (pipelines: sqlite:///<root>/mlflow.db,
    root being the folder that holds conf/), as an absolute URI; without one, a one-line TrackingError."""
    from pipelines import cli

    monkeypatch.delenv(tracking.DEFAULT_STORE_VAR, raising=False)
    with pytest.raises(tracking.TrackingError, match="tracking.uri is not set") as info:
        tracking.resolve_uri(None)
    assert "\n" not in str(info.value)
    cli.configure()
    uri = tracking.resolve_uri(None)
    path = tracking.sqlite_path(uri)
    assert uri.startswith("sqlite:////") and path.is_absolute()
    assert path.name == "mlflow.db" and (path.parent / "conf" / "config.yaml").is_file()
    monkeypatch.delenv(tracking.DEFAULT_STORE_VAR)
    monkeypatch.chdir(tmp_path)
    tracking.configure_environment(default_store="here.db")  # a relative default resolves like tracking.uri
    assert tracking.resolve_uri(None) == tracking.resolve_uri("") == f"sqlite:///{tmp_path}/here.db"


def test_relative_sqlite_uri_is_made_absolute(tmp_path, monkeypatch):
    """A relative sqlite path resolves against the current folder, so every job writes the same file."""
    monkeypatch.chdir(tmp_path)
    assert tracking.resolve_uri("sqlite:///runs/x.db") == f"sqlite:///{tmp_path}/runs/x.db"
    assert tracking.resolve_uri("y.db") == f"sqlite:///{tmp_path}/y.db"


def test_file_store_is_refused(tmp_path):
    """A directory (MLflow's file store) is refused with a one-line TrackingError naming the key."""
    with pytest.raises(tracking.TrackingError, match=r"tracking.uri=.*file store is not supported") as info:
        tracking.resolve_uri(str(tmp_path))
    assert "\n" not in str(info.value)


def test_artifacts_go_beside_the_sqlite_file_and_are_left_to_a_server(tmp_path):
    """A new experiment's artifacts are <db folder>/mlartifacts/<name> on SQLite, the server's choice on http."""
    uri = f"sqlite:///{tmp_path}/s.db"
    assert tracking.artifact_location_for(uri, "table 2") == (tmp_path / "mlartifacts" / "table_2").as_uri()
    assert tracking.artifact_location_for("http://127.0.0.1:5000", "table2") is None


def test_ensure_experiment_creates_once_and_names_the_artifact_root(tmp_store):
    """The experiment is created on first call; later calls return the same id; artifacts sit beside the db."""
    first = tracking.ensure_experiment(tmp_store, "exp")
    assert tracking.ensure_experiment(tmp_store, "exp") == first
    exp = tracking.client(tmp_store).get_experiment(first)
    assert exp.name == "exp" and exp.artifact_location.endswith("/store/mlartifacts/exp")


def test_ensure_experiment_survives_parallel_processes_on_a_new_database(tmp_path):
    """Three processes racing on a new SQLite file all get the one experiment id and none crashes."""
    uri = f"sqlite:///{tmp_path}/race.db"
    code = ("import sys; from qpp import tracking; "
            "print(tracking.ensure_experiment(sys.argv[1], 'raced'))")
    procs = [subprocess.Popen([sys.executable, "-c", code, uri], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(3)]
    results = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], [err[-500:] for _, err in results]
    ids = {out.strip().splitlines()[-1] for out, _ in results}
    assert len(ids) == 1
    names = [e.name for e in tracking.client(uri).search_experiments()]
    assert names.count("raced") == 1 and "Default" in names


def test_unreachable_server_fails_fast_with_one_line():
    """An http URI where nothing listens raises TrackingError within a few seconds, naming the URI."""
    start = time.monotonic()
    with pytest.raises(tracking.TrackingError, match="cannot reach the MLflow tracking server at http://127.0.0.1:9"):
        tracking.ensure_experiment("http://127.0.0.1:9", "x")
    assert time.monotonic() - start < 5


def test_run_key_ignores_tracking_hydra_and_rerun_only():
    """The run key changes with what a run computes (the seed), not with where it is logged or rerun."""
    base = {"seed": 0, "algorithm": {"name": "q"}, "tracking": {"uri": "a"}, "rerun": False}
    same = {**base, "tracking": {"uri": "b"}, "rerun": True, "hydra": {"job": {"num": 3}}}
    assert tracking.run_key(base) == tracking.run_key(same)
    assert tracking.run_key(base) != tracking.run_key({**base, "seed": 1})
    assert len(tracking.run_key(base)) == 64


def test_flatten_params_dots_keys_and_hashes_layouts():
    """Params are dotted keys with command-line spellings; multi-line values become a short sha256."""
    params = tracking.flatten_params({"map": {"layout": "S..\n..G\n", "start": [0, 1], "file": None},
                                      "algorithm": {"apf": {"enabled": True}, "alpha": 0.3}, "experiment": None})
    assert params["map.layout"].startswith("sha256:") and len(params["map.layout"]) == len("sha256:") + 16
    assert params["map.start"] == "[0, 1]" and params["map.file"] == "null"
    assert params["algorithm.apf.enabled"] == "true" and params["algorithm.alpha"] == "0.3"
    assert params["experiment"] == "null"


def test_log_series_batches_and_skips_nan(tmp_store):
    """A 2500-point series is logged whole (three batches) with step = episode, NaN entries left out."""
    eid = tracking.ensure_experiment(tmp_store, "series")
    c = tracking.client(tmp_store)
    run_id = c.create_run(eid).info.run_id
    values = [float(i) if i % 10 else math.nan for i in range(1, 2501)]
    n = tracking.log_series(c, run_id, {"v": values, "w": [1.0] * 2500}, range(1, 2501), prefix="train/")
    assert n == 2250 + 2500
    history = c.get_metric_history(run_id, "train/v")
    assert len(history) == 2250 and {m.step for m in history} == {i for i in range(1, 2501) if i % 10}
    assert len(c.get_metric_history(run_id, "train/w")) == 2500


def _history(c, run_id, key):
    return sorted((m.step, m.timestamp, m.value) for m in c.get_metric_history(run_id, key))


def test_bulk_insert_stores_what_log_batch_stores(tmp_store, monkeypatch):
    """The SQL fast path is taken with the pinned MLflow and leaves the same histories and latest values
    (what search_runs returns) as log_batch, also when a newer value of a key was logged before."""
    from mlflow.entities import Metric

    eid = tracking.ensure_experiment(tmp_store, "bulk")
    c = tracking.client(tmp_store)
    taken = []
    real = _mlflow.insert_metrics
    monkeypatch.setattr(_mlflow, "insert_metrics", lambda *a: taken.append(real(*a)) or taken[-1])
    series = {"up": [float(i) for i in range(1, 301)], "down": [300.0 - i for i in range(300)],
              "gap": [math.nan if i % 3 else 0.5 * i for i in range(300)]}
    runs = {}
    for path in ("bulk", "log_batch"):
        if path == "log_batch":
            monkeypatch.setattr(_mlflow, "sql_store", lambda c: None)  # as on a server
        run_id = c.create_run(eid).info.run_id
        c.log_batch(run_id, metrics=[Metric("train/up", -1.0, 0, 500)], synchronous=True)  # newer, logged first
        tracking.log_series(c, run_id, series, range(1, 301), prefix="train/")
        tracking.log_metrics(c, run_id, {"episodes": 42, "censored": None})
        runs[path] = run_id
    assert taken == [True, True, False, False]  # the log_batch run's series and metrics went to log_batch
    fast, slow = runs["bulk"], runs["log_batch"]
    for key in ("train/up", "train/down", "train/gap"):
        assert [h[0] for h in _history(c, fast, key)] == [h[0] for h in _history(c, slow, key)]
        assert [h[2] for h in _history(c, fast, key)] == [h[2] for h in _history(c, slow, key)]
    assert len(_history(c, fast, "train/up")) == 301 and len(_history(c, fast, "train/gap")) == 100
    latest = c.get_run(fast).data.metrics
    assert latest == c.get_run(slow).data.metrics
    assert latest == {"train/up": -1.0, "train/down": 1.0, "train/gap": 148.5, "episodes": 42.0}
    found = c.search_runs([eid], filter_string="metrics.`train/down` = 1", max_results=10)
    assert {r.info.run_id for r in found} == {fast, slow}


def test_bulk_insert_falls_back_on_values_already_stored(tmp_store):
    """Logging a series twice (same values, steps and timestamp) takes log_batch, which skips duplicates."""
    eid = tracking.ensure_experiment(tmp_store, "twice")
    c = tracking.client(tmp_store)
    run_id = c.create_run(eid).info.run_id
    rows = [("train/x", float(i), 1000, i) for i in range(50)]
    assert _mlflow.insert_metrics(c, run_id, rows) is True
    assert _mlflow.insert_metrics(c, run_id, rows + [("train/x", 99.0, 1000, 99)]) is False
    assert len(_history(c, run_id, "train/x")) == 50  # the failed insert left nothing behind
    tracking.log_rows(c, run_id, rows + [("train/x", 99.0, 1000, 99)])
    assert len(_history(c, run_id, "train/x")) == 51 and c.get_run(run_id).data.metrics == {"train/x": 99.0}


@pytest.mark.parametrize("key", ["train/a b", "x:y-z.w", "../up", "a//b", "/abs", "bad!", "k" * 251])
def test_bulk_insert_takes_only_names_mlflow_accepts(tmp_store, key):
    """A name MLflow refuses goes to log_batch and fails there with MLflow's message; others are inserted."""
    from mlflow.exceptions import MlflowException
    from mlflow.utils.validation import _validate_metric

    eid = tracking.ensure_experiment(tmp_store, "names")
    c = tracking.client(tmp_store)
    run_id = c.create_run(eid).info.run_id
    try:
        _validate_metric(key, 1.0, 0, 0)  # what log_batch checks of each value
        accepted = True
    except MlflowException:
        accepted = False
    assert _mlflow.insert_metrics(c, run_id, [(key, 1.0, 0, 0)]) is accepted
    if not accepted:
        with pytest.raises(MlflowException):
            tracking.log_series(c, run_id, {key: [1.0]}, [0])


def test_bulk_insert_refuses_a_deleted_run_like_log_batch(tmp_store):
    """A deleted run cannot take metrics on either path: the same MlflowException."""
    from mlflow.exceptions import MlflowException

    eid = tracking.ensure_experiment(tmp_store, "deleted")
    c = tracking.client(tmp_store)
    run_id = c.create_run(eid).info.run_id
    c.delete_run(run_id)
    with pytest.raises(MlflowException, match="must be in the 'active' state"):
        tracking.log_series(c, run_id, {"x": [1.0, 2.0]}, [1, 2])


def test_known_experiment_only_trusts_experiments_checked_with_this_mlflow(tmp_store):
    """An experiment ensure_experiment made (or opened) is read back by sqlite3; one MLflow made alone, a
    deleted one, one checked by another MLflow version, a missing name or file give None."""
    assert tracking.known_experiment(tmp_store.replace("mlflow.db", "none.db"), "x") is None
    eid = tracking.ensure_experiment(tmp_store, "checked")
    c = tracking.client(tmp_store)
    assert tracking.known_experiment(tmp_store, "checked") == (eid, c.get_experiment(eid).artifact_location)
    assert tracking.known_experiment(tmp_store, "missing") is None
    plain = c.create_experiment("plain")
    assert tracking.known_experiment(tmp_store, "plain") is None
    assert tracking.ensure_experiment(tmp_store, "plain") == plain  # opening it checks it
    assert tracking.known_experiment(tmp_store, "plain")[0] == plain
    c.set_experiment_tag(plain, tracking.CHECKED_TAG, "2.0.0")
    assert tracking.known_experiment(tmp_store, "plain") is None
    c.delete_experiment(eid)
    assert tracking.known_experiment(tmp_store, "checked") is None


def test_known_experiment_reads_the_store_without_importing_mlflow(tmp_store):
    """The launching process of a sweep into a known experiment never pays MLflow's imports."""
    eid = tracking.ensure_experiment(tmp_store, "fast")
    code = ("import sys; from qpp import tracking; print(tracking.known_experiment(sys.argv[1], 'fast')[0]); "
            "print(sorted(m for m in ('mlflow', 'sqlalchemy', 'alembic') if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code, tmp_store], capture_output=True, text=True, check=True)
    assert proc.stdout.split("\n")[:2] == [eid, "[]"]


def test_log_metrics_leaves_out_none_and_nan(tmp_store):
    """Summary metrics that are None (censored) or NaN are not logged at all."""
    eid = tracking.ensure_experiment(tmp_store, "summary")
    c = tracking.client(tmp_store)
    run_id = c.create_run(eid).info.run_id
    tracking.log_metrics(c, run_id, {"a": 1, "b": None, "c": math.nan, "d": 2.5})
    assert c.get_run(run_id).data.metrics == {"a": 1.0, "d": 2.5}


def test_mark_stale_running_kills_only_running_runs_of_that_key(tmp_store):
    """RUNNING runs with the key end KILLED with a reason; FINISHED ones and other keys are untouched."""
    eid = tracking.ensure_experiment(tmp_store, "stale")
    c = tracking.client(tmp_store)
    key, other = "a" * 64, "b" * 64
    running = c.create_run(eid, tags={"qpp.run_key": key}).info.run_id
    finished = c.create_run(eid, tags={"qpp.run_key": key}).info.run_id
    c.set_terminated(finished, "FINISHED")
    foreign = c.create_run(eid, tags={"qpp.run_key": other}).info.run_id
    assert tracking.mark_stale_running(c, eid, key, "left over") == [running]
    assert c.get_run(running).info.status == "KILLED" and c.get_run(running).data.tags["qpp.error"] == "left over"
    assert c.get_run(finished).info.status == "FINISHED" and c.get_run(foreign).info.status == "RUNNING"
    assert [r.info.run_id for r in tracking.find_runs(c, eid, key)] == [finished]


def test_git_commit_is_a_sha_or_unknown():
    """The code version tag is HEAD's 40-hex sha (with -dirty for local changes) or 'unknown'."""
    commit = tracking.git_commit()
    assert commit == "unknown" or (len(commit.removesuffix("-dirty")) == 40
                                   and all(ch in "0123456789abcdef" for ch in commit.removesuffix("-dirty")))


def test_experiment_name_defaults():
    """tracking.experiment wins, then the experiment config's name, then 'default'."""
    assert tracking.experiment_name({"tracking": {"experiment": "mine"}, "experiment": {"name": "t2"}}) == "mine"
    assert tracking.experiment_name({"tracking": {"experiment": None}, "experiment": {"name": "t2"}}) == "t2"
    assert tracking.experiment_name({"tracking": {"experiment": None}, "experiment": None}) == "default"


def test_sqlite_folder_is_created(tmp_path):
    """A store in a folder that does not exist yet is created with its folder."""
    uri = f"sqlite:///{tmp_path}/deep/er/s.db"
    tracking.ensure_experiment(uri, "e")
    assert Path(tmp_path, "deep", "er", "s.db").is_file()


def test_target_resolves_the_store_once_with_its_experiment_and_artifacts(tmp_path, monkeypatch):
    """`target` of a config: the absolute URI, the experiment's name and a new experiment's artifact location."""
    monkeypatch.chdir(tmp_path)
    cfg = {"tracking": {"uri": "runs/x.db", "experiment": None, "artifacts": None}, "experiment": {"name": "table2"}}
    t = tracking.target(cfg)
    assert t == tracking.Target(f"sqlite:///{tmp_path}/runs/x.db", "table2",
                                (tmp_path / "runs" / "mlartifacts" / "table2").as_uri())
    assert t.db == tmp_path / "runs" / "x.db" and not t.server
    server = tracking.target({"tracking": {"uri": "http://h:5000/", "artifacts": "s3://b/a"}})
    assert (server.uri, server.experiment, server.artifact_location) == ("http://h:5000", "default", "s3://b/a/default")
    assert server.server and server.db is None


def test_open_experiment_ensures_once_per_process_and_store_file(tmp_path, monkeypatch):
    """A run's callback and its job open the experiment with one ensure_experiment; a store replaced at the same
    path (another file) is opened anew, and so is every target after `forget`."""
    from qpp.tracking import experiments

    calls = []
    real = experiments._ensure
    monkeypatch.setattr(experiments, "_ensure", lambda *a: calls.append(a) or real(*a))
    t = tracking.target({"tracking": {"uri": f"sqlite:///{tmp_path}/s.db"}, "experiment": {"name": "once"}})
    first = tracking.open_experiment(t)
    assert tracking.open_experiment(t) == first and len(calls) == 1
    assert calls[0] == (t.uri, "once", t.artifact_location)
    copy = tmp_path / "copy.db"
    copy.write_bytes((tmp_path / "s.db").read_bytes())
    copy.replace(tmp_path / "s.db")
    assert tracking.open_experiment(t) == first and len(calls) == 2
    assert tracking.open_experiment(t) == first and len(calls) == 2
    tracking.forget()
    assert tracking.open_experiment(t) == first and len(calls) == 3


def test_open_experiment_asks_a_server_again_each_time(monkeypatch):
    """The experiment of a server is opened once, but every later job still checks the server: a server gone
    since is the one-line TrackingError, not MLflow's retries."""
    from qpp.tracking import experiments

    monkeypatch.setattr(experiments, "_ensure", lambda *a: "7")  # as if the server had answered the first time
    t = tracking.target({"tracking": {"uri": "http://127.0.0.1:9"}})
    try:
        assert tracking.open_experiment(t) == "7"
        with pytest.raises(tracking.TrackingError, match="cannot reach the MLflow tracking server at http://127.0.0.1:9"):
            tracking.open_experiment(t)
    finally:
        tracking.forget()
