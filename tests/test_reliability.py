"""Reliability: full and read-only folders, faults inside a run, parallel workers, determinism, security.

Every fault is made real: read-only and full folders are tmpfs mounts (root), or a ``chmod 0o555`` folder for a
non-root user; runs and sweeps go through ``python -m pipelines.train`` in a subprocess, as a user runs them,
into temporary SQLite stores. Failures inside the training loop are injected by replacing a kernel in the
subprocess. The sweeps the determinism tests compare are run once per module (`det`).
"""

from __future__ import annotations

import ast
import errno
import hashlib
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from conftest import (CONF_DIR, all_runs, artifact_dir, by_preset, compose_config, free_port, run_pipeline,
                      start_mlflow_server, stop_mlflow_server, sweep_done)
from qpp import tracking

ROOT = CONF_DIR.parent
"""The project root."""


# --------------------------------------------------------------------------------------------------
# helpers


def _rsf(stderr: str) -> tuple[int, int, int]:
    """(run, skipped, failed) of the sweep's closing line (`conftest.sweep_done`), never of a progress line."""
    c = sweep_done(stderr)
    return c["run"], c["skipped"], c["failed"]


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    """The single non-blank stderr line of a refused command (asserted: exactly one, ``error: ``, no traceback)."""
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr + proc.stdout
    return lines[0]


def sha(path: Path) -> str:
    """sha256 of a file; of its decompressed content for a ``.gz`` file (the episode records artifact)."""
    import gzip

    data = path.read_bytes()
    return hashlib.sha256(gzip.decompress(data) if path.suffix == ".gz" else data).hexdigest()


def fingerprints(runs) -> dict:
    """run key -> what must be bit-identical: summary metrics (without wall time), episodes.csv and q_table.npy."""
    out = {}
    for r in runs:
        folder = artifact_dir(r)
        out[r.data.tags["qpp.run_key"]] = {
            "metrics": {k: v for k, v in sorted(r.data.metrics.items()) if k != "train_seconds"},
            "episodes.csv": sha(folder / "episodes.csv.gz"), "q_table.npy": sha(folder / "q_table.npy")}
    return out


def _mount_tmpfs(path: Path, options: str) -> bool:
    """Mount a tmpfs at `path` (created); False when this user may not mount."""
    path.mkdir(parents=True, exist_ok=True)
    if shutil.which("mount") is None:
        return False
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True)
    return proc.returncode == 0


def _umount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], capture_output=True)


def _fill(folder: Path) -> None:
    """Write into `folder` until its file system is full."""
    with open(folder / "filler", "wb", buffering=0) as fh:
        try:
            while True:
                fh.write(b"\0" * 4096)
        except OSError as e:
            assert e.errno == errno.ENOSPC


@pytest.fixture
def readonly_dir(tmp_path):
    """A real read-only folder: a read-only tmpfs (root), else a chmod 0o555 folder (a non-root user)."""
    path = tmp_path / "readonly"
    if _mount_tmpfs(path, "ro,size=100k"):
        yield path
        _umount(path)
        return
    if os.geteuid() == 0:
        pytest.fail("root without the right to mount: no folder is read-only to root (run as root with "
                    "CAP_SYS_ADMIN, or as a non-root user)")
    path.chmod(0o555)
    yield path
    path.chmod(0o755)


def _tmpfs_or_skip(path: Path, size: str) -> Path:
    if not _mount_tmpfs(path, f"size={size}"):
        pytest.skip("a full disk is a small tmpfs: mounting one needs root (CAP_SYS_ADMIN)")
    return path


@pytest.fixture
def full_dir(tmp_path):
    """A folder on a tmpfs that is full (every write of a byte fails with ENOSPC)."""
    path = _tmpfs_or_skip(tmp_path / "full", "64k")
    _fill(path)
    yield path
    _umount(path)


@pytest.fixture
def small_dir(tmp_path):
    """A folder on a 16 KiB tmpfs: room for a few small files, not for a run's artifacts."""
    path = _tmpfs_or_skip(tmp_path / "small", "16k")
    yield path
    _umount(path)


@pytest.fixture
def mid_dir(tmp_path):
    """A folder on a 512 KiB tmpfs: room for a few jobs' folders until a test fills it."""
    path = _tmpfs_or_skip(tmp_path / "mid", "512k")
    yield path
    _umount(path)


TINY = ["experiment=table2", "seed=0", "train.max_episodes=120"]
"""A two-job sweep: table2's presets (q, sspfq), seed 0, 120 episodes at most."""


# --------------------------------------------------------------------------------------------------
# read-only and full folders


def test_readonly_artifact_folder_is_one_line_exit_2_and_no_run(readonly_dir, tmp_path, tmp_store):
    """tracking.artifacts on a read-only folder: one `error:` line naming it, exit 2, no MLflow run."""
    uri = tmp_store
    proc = run_pipeline(["seed=0", "train.max_episodes=20", f"tracking.uri={uri}",
                         f"tracking.artifacts={readonly_dir}/art", f"hydra.run.dir={tmp_path}/run"], cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert str(readonly_dir) in one_error_line(proc)
    assert all_runs(uri) == []


def test_readonly_output_folder_is_one_line_exit_2_and_no_run(readonly_dir, tmp_path, tmp_store):
    """hydra.run.dir on a read-only folder: one `error:` line naming it, exit 2, no MLflow run."""
    uri = tmp_store
    proc = run_pipeline(["seed=0", "train.max_episodes=20", f"tracking.uri={uri}",
                         f"hydra.run.dir={readonly_dir}/run"], cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert f"{readonly_dir}/run" in one_error_line(proc)
    assert all_runs(uri) == []


def test_readonly_sweep_folder_stops_the_sweep_before_any_job(readonly_dir, tmp_path, tmp_store):
    """hydra.sweep.dir on a read-only folder: one `error:` line naming it, exit 2, no job started, no run."""
    uri = tmp_store
    proc = run_pipeline(["-m", *TINY, f"tracking.uri={uri}", f"hydra.sweep.dir={readonly_dir}/sw"], cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert f"{readonly_dir}/sw" in one_error_line(proc)
    assert all_runs(uri) == []


def test_readonly_store_folder_is_a_tracking_error_naming_it(readonly_dir):
    """An SQLite store in a read-only folder is a one-line TrackingError naming the folder, not a traceback."""
    with pytest.raises(tracking.TrackingError, match=re.escape(str(readonly_dir))) as info:
        tracking.ensure_experiment(f"sqlite:///{readonly_dir}/s.db", "x")
    assert "\n" not in str(info.value)


def test_sweep_into_a_known_experiment_of_a_store_turned_readonly_stops_before_any_job(tmp_path):
    """The launcher's sqlite3 shortcut to a known experiment never hides a read-only store: one line naming
    it, exit 2, no job."""
    folder = _tmpfs_or_skip(tmp_path / "store", "4m")
    try:
        uri = f"sqlite:///{folder}/s.db"
        code = "import sys; from qpp import tracking; tracking.ensure_experiment(sys.argv[1], 'table2')"
        subprocess.run([sys.executable, "-c", code, uri], check=True, capture_output=True)
        assert tracking.known_experiment(uri, "table2") is not None
        subprocess.run(["mount", "-o", "remount,ro", str(folder)], check=True, capture_output=True)
        assert tracking.known_experiment(uri, "table2") is None
        proc = run_pipeline(["-m", *TINY, f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path}/sw"], cwd=tmp_path)
    finally:
        _umount(folder)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert str(folder) in one_error_line(proc) and "read-only" in one_error_line(proc)
    assert not (tmp_path / "sw").exists() or not any(p.is_dir() for p in (tmp_path / "sw").glob("[0-9]*"))


def test_run_job_in_a_readonly_output_folder_raises_output_error_and_logs_no_run(readonly_dir, compose, tmp_store):
    """run_job with its output folder read-only raises OutputError naming it before any MLflow run exists."""
    from qpp.run import OutputError, run_job

    with pytest.raises(OutputError, match=re.escape(str(readonly_dir / "job"))):
        run_job(compose(["seed=0", "train.max_episodes=20", f"tracking.uri={tmp_store}"]),
                output_dir=readonly_dir / "job", show_progress=False)
    assert all_runs(tmp_store) == []


def test_full_artifact_folder_is_one_line_exit_2_and_no_run(full_dir, tmp_path, tmp_store):
    """tracking.artifacts on a full disk: one `error:` line naming the folder, exit 2, no MLflow run."""
    uri = tmp_store
    proc = run_pipeline(["seed=0", "train.max_episodes=20", f"tracking.uri={uri}",
                         f"tracking.artifacts={full_dir}/art", f"hydra.run.dir={tmp_path}/run"], cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-3000:]
    line = one_error_line(proc)
    assert str(full_dir) in line and "No space left on device" in line
    assert all_runs(uri) == []


def test_full_output_folder_is_one_line_exit_2_and_no_run(full_dir, tmp_path, tmp_store):
    """hydra.run.dir on a full disk: one `error:` line naming it, exit 2, no MLflow run."""
    uri = tmp_store
    proc = run_pipeline(["seed=0", "train.max_episodes=20", f"tracking.uri={uri}", f"hydra.run.dir={full_dir}/run"],
                        cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert f"{full_dir}/run" in one_error_line(proc)
    assert all_runs(uri) == []


def test_store_on_a_full_disk_is_a_tracking_error_and_leaves_no_database(full_dir):
    """A new SQLite store on a full disk is a one-line TrackingError, and no half-created database is left."""
    with pytest.raises(tracking.TrackingError, match="database or disk is full") as info:
        tracking.ensure_experiment(f"sqlite:///{full_dir}/s.db", "x")
    assert "\n" not in str(info.value) and not (full_dir / "s.db").exists()


def test_artifact_folder_filling_up_during_a_sweep_fails_the_run_and_the_sweep_goes_on(small_dir, tmp_path, tmp_store):
    """Artifacts filling the disk mid-run: that run ends FAILED (qpp.error names the folder), the next job still
    starts (refused: the disk is full), the summary lists both, exit 2, and no run is FINISHED or RUNNING."""
    uri = tmp_store
    proc = run_pipeline(["-m", *TINY, f"tracking.uri={uri}", f"tracking.artifacts={small_dir}/art",
                         f"hydra.sweep.dir={tmp_path}/sw"], cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert _rsf(proc.stderr) == (0, 0, 2)
    assert "failed: job 0" in proc.stderr and "invalid: job 1" in proc.stderr
    (run,) = all_runs(uri, "table2")
    assert run.info.status == "FAILED" and run.data.tags["qpp.preset"] == "q"
    error = run.data.tags["qpp.error"]
    assert error.startswith("OutputError: cannot write the run's artifacts to ") and str(small_dir) in error
    assert "No space left on device" in error
    assert "Traceback" not in proc.stderr


FILL_DURING_SECOND_JOB = """
import os, sys
import qpp.learn as L
real = L.train
def train(algo, grid, seed, *a, **k):
    result = real(algo, grid, seed, *a, **k)
    if seed == 1:  # the second job: the sweep folder's disk fills up while it trains
        with open(os.path.join(os.environ["QPP_TEST_FILL"], "filler"), "wb", buffering=0) as fh:
            try:
                while True:
                    fh.write(b"\\0" * 4096)
            except OSError:
                pass
    return result
L.train = train
from pipelines.train import cli
sys.exit(cli())
"""


@pytest.mark.slow
def test_sweep_folder_filling_up_stops_with_one_line_a_summary_and_a_consistent_store(mid_dir, tmp_path):
    """The sweep folder's disk filling up during job 1: job 0 stays FINISHED, job 1 ends FAILED, the sweep stops
    with an `error:` line naming the folder and its summary, exit 2; rerun once space is back, it completes."""
    uri = f"sqlite:///{tmp_path}/s.db"
    args = ["-m", "experiment=table2", "algorithm=q", "seed=0,1,2", "train.max_episodes=50", f"tracking.uri={uri}"]
    proc = run_pipeline([*args, f"hydra.sweep.dir={mid_dir}/sw"], cwd=tmp_path, code=FILL_DURING_SECOND_JOB,
                        env={"QPP_TEST_FILL": str(mid_dir)})
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert f"error: cannot write the Hydra folder {mid_dir}/sw: No space left on device" in proc.stderr
    assert sweep_done(proc.stderr)["jobs"] == 1 and _rsf(proc.stderr)[0] == 1
    assert "(2 never reported)" in [x for x in proc.stderr.splitlines() if x.startswith("qpp sweep stopped:")][0]
    assert "Traceback" not in proc.stderr
    status = {r.data.tags["qpp.seed"]: r.info.status for r in all_runs(uri, "table2")}
    assert status == {"0": "FINISHED", "1": "FAILED"}
    (mid_dir / "filler").unlink()
    again = run_pipeline([*args, f"hydra.sweep.dir={tmp_path}/sw2"], cwd=tmp_path)
    assert again.returncode == 0 and _rsf(again.stderr)[:2] == (2, 1), again.stderr[-3000:]
    finished = [r.data.tags["qpp.seed"] for r in all_runs(uri, "table2") if r.info.status == "FINISHED"]
    assert sorted(finished) == ["0", "1", "2"]


# --------------------------------------------------------------------------------------------------
# names that become folder names; names in reports


@pytest.mark.parametrize("overrides", [["map.name=../../x"], ["map.name='a b|c'"], ["algorithm.name=a/b"],
                                       ["map.name=.hidden"], ["experiment=table2", "experiment.name=../t"]],
                         ids=lambda o: " ".join(o))
def test_unsafe_name_is_refused_before_any_run(overrides, compose):
    """A map, preset or experiment name that is not a safe file-name part is a ConfigError naming its key."""
    from qpp.run import prepare
    from qpp.config import ConfigError

    key = overrides[-1].split("=")[0]
    with pytest.raises(ConfigError, match=re.escape(f"config key {key}=")):
        prepare(compose(overrides))


def test_every_shipped_name_is_a_safe_name():
    """Every name in conf/ (presets, ablation members, maps, experiments) passes the folder-name check."""
    from qpp.run import check_name

    names = [m.group(1) for p in CONF_DIR.rglob("*.yaml")
             for m in re.finditer(r"^\s*name: *([^\s#]+)", p.read_text(), re.M) if m.group(1) != "null"]
    assert len(names) > 30
    for name in names:
        check_name("name", name)


def test_map_name_that_would_escape_the_run_folder_creates_nothing(tmp_path):
    """map.name=../../../x on the command line: exit 2 with one line, and no folder or file is made anywhere."""
    work = tmp_path / "work"
    work.mkdir()
    proc = run_pipeline(["map.name=../../../x", f"tracking.uri=sqlite:///{tmp_path}/s.db"], cwd=work)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert "map.name='../../../x'" in one_error_line(proc)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"] and list(work.iterdir()) == []


def test_sweep_value_that_would_escape_the_sweep_folder_stops_the_sweep_before_any_job(tmp_path):
    """One swept value map.name=../b: exit 2 with one line naming it; no job folder, no store, no run."""
    work = tmp_path / "work"
    work.mkdir()
    proc = run_pipeline(["-m", "map.name=ok,../b", f"tracking.uri=sqlite:///{tmp_path}/s.db",
                         f"hydra.sweep.dir={work}/sw"], cwd=work)
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert "map.name='../b'" in one_error_line(proc)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"] and list(work.iterdir()) == []


def test_odd_map_file_name_runs_and_is_escaped_in_the_report(tmp_path, tmp_store):
    """A Moving AI file named 'a b|c*<x>.map' runs (the stem is its name) and the report escapes it in its table."""
    from qpp.maps import PACKAGED_MAPS
    from qpp.report import build_report
    from qpp.run import run_job

    odd = tmp_path / "a b|c*<x>.map"
    shutil.copyfile(PACKAGED_MAPS / "empty-8-8.map", odd)
    cfg = compose_config(["map=empty-8-8", "map.name=null", f"map.file='{odd}'", "tracking.experiment=movingai",
                          f"tracking.uri={tmp_store}"])
    assert run_job(cfg, output_dir=tmp_path / "job", show_progress=False)["status"] == "FINISHED"
    runs = all_runs(tmp_store)
    assert [(r.data.tags["qpp.map"], r.data.tags["qpp.map_family"]) for r in runs] == [("a b|c*<x>-scen2", "a b|c*<x>")]
    text = build_report(tmp_store, tmp_path / "r", experiments=["movingai"], bootstrap=50).path.read_text()
    rows = [line for line in text.splitlines() if line.startswith("| a b")]
    assert rows and all(r.startswith("| a b\\|c\\*&lt;x&gt; | ") for r in rows)
    assert "<x>" not in text


# --------------------------------------------------------------------------------------------------
# security


def _mlflow_commands(text: str) -> list[str]:
    """Every ``mlflow ui`` / ``mlflow server`` command of `text`, continuation lines joined."""
    joined = re.sub(r"\\\n\s*", " ", text)
    return [m.group(0) for m in re.finditer(r"mlflow(?:\)|\b)\s+(?:ui|server)\b[^\n]*", joined)]


def test_mlflow_ui_and_server_commands_bind_to_localhost():
    """Every mlflow ui/server command in the Makefile, README, docs/, pipeline and UI docstrings passes --host 127.0.0.1."""
    import pipelines.train
    import pipelines.ui
    import qpp.tracking.ui

    sources = {"Makefile": (ROOT / "Makefile").read_text(), "README.md": (ROOT / "README.md").read_text(),
               "pipelines/train.py": pipelines.train.__doc__, "pipelines/ui.py": pipelines.ui.__doc__,
               "qpp/tracking/ui.py": qpp.tracking.ui.__doc__,
               **{f"docs/{p.name}": p.read_text() for p in sorted((ROOT / "docs").glob("*.md"))}}
    commands = {name: _mlflow_commands(text) for name, text in sources.items()}
    assert commands["Makefile"] and commands["qpp/tracking/ui.py"], commands  # the check has commands to check
    for name, found in commands.items():
        for command in found:
            assert re.search(r"--host[ =]127\.0\.0\.1\b", command), f"{name}: {command}"


def test_mlflow_server_default_host_is_localhost():
    """MLflow's own server command defaults to 127.0.0.1 (what a command without --host would bind to)."""
    from mlflow import cli

    (host,) = [p for p in cli.cli.commands["server"].params if p.name == "host"]
    assert host.default == "127.0.0.1"


def _py_files() -> list[Path]:
    return sorted(p for d in ("qpp", "pipelines", "benchmarks", "tests") for p in (ROOT / d).rglob("*.py"))


def test_every_numpy_load_refuses_pickles():
    """Every np.load call in the project's code passes allow_pickle=False, and no module imports pickle."""
    loads, offenders = 0, []
    for path in _py_files():
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "load" \
                    and isinstance(node.func.value, ast.Name) and node.func.value.id in ("np", "numpy"):
                loads += 1
                safe = any(k.arg == "allow_pickle" and isinstance(k.value, ast.Constant) and k.value.value is False
                           for k in node.keywords)
                if not safe:
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
            if isinstance(node, (ast.Import, ast.ImportFrom)) and path.parts[-2] != "tests":
                names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                if any(n.split(".")[0] in ("pickle", "cPickle", "dill") for n in names):
                    offenders.append(f"{path.relative_to(ROOT)}:{node.lineno} imports pickle")
    assert loads >= 1 and offenders == []


def test_report_never_unpickles_a_q_table_artifact(tmp_path):
    """A q_table.npy holding a pickle that would run code is refused by the report (and the payload is live)."""
    from omegaconf import OmegaConf

    from qpp.report.sections.maps import _learned

    sentinel = tmp_path / "pwned"

    class Payload:
        def __reduce__(self):
            return (open, (str(sentinel), "w"))

    q_path = tmp_path / "q_table.npy"
    np.save(q_path, np.array([Payload()], dtype=object), allow_pickle=True)
    cfg_path = tmp_path / "config.yaml"
    OmegaConf.save(compose_config(["map=env1"]), cfg_path)
    runs = pd.DataFrame([{"run_id": "r1", "used": True, "map": "env1", "outcome": "converged",
                          "experiment": "table2", "preset": "sspfq", "seed": "0"}])
    files = {"config.yaml": cfg_path, "q_table.npy": q_path}
    ctx = SimpleNamespace(runs=runs, store=SimpleNamespace(artifact=lambda run_id, name: files.get(name)))
    grid, path, label = _learned(ctx, "env1")
    assert (grid, path, label) == (None, None, "no readable q_table.npy artifact")
    assert not sentinel.exists()
    with open(q_path, "rb") as fh:  # the control: unpickling it does run the payload
        np.lib.format.read_array(fh, allow_pickle=True)
    assert sentinel.exists()


# --------------------------------------------------------------------------------------------------
# faults inside a run; an unreachable server


KERNEL_FAILS_INSIDE_THE_LOOP = """
import sys
import qpp.learn.pieces.share_set as share_set
real, calls = share_set.sq_update, [0]
def sq_update(Q, *a, **k):  # the chain-update kernel, called inside the episode loop of chain presets (sspfq)
    calls[0] += Q.shape[0] == 400  # env1's runs (not the numba warm-up on a tiny map)
    if calls[0] == 3:
        raise RuntimeError("injected kernel failure in episode loop")
    return real(Q, *a, **k)
share_set.sq_update = sq_update
from pipelines.train import cli
sys.exit(cli())
"""


def test_failure_inside_the_training_loop_fails_that_run_and_the_sweep_goes_on(tmp_path, tmp_store):
    """A kernel raising mid-training: that run ends FAILED (error tag, no metric), the other job FINISHES, the
    summary counts 1 failed with its error, and the exit status is 1."""
    uri = tmp_store
    proc = run_pipeline(["-m", *TINY, f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path}/sw"], cwd=tmp_path,
                        code=KERNEL_FAILS_INSIDE_THE_LOOP)
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert _rsf(proc.stderr) == (1, 0, 1)
    assert re.search(r"failed: job \d \(algorithm=sspfq .*\): RuntimeError: injected kernel failure", proc.stderr)
    runs = by_preset(all_runs(uri, "table2"))
    failed = runs["sspfq"]
    assert failed.info.status == "FAILED"
    assert failed.data.tags["qpp.error"] == "RuntimeError: injected kernel failure in episode loop"
    assert failed.data.metrics == {}  # nothing of the broken training is logged
    assert runs["q"].info.status == "FINISHED"


def test_unreachable_server_stops_a_sweep_within_seconds_before_any_job(tmp_path):
    """tracking.uri naming a server where nothing listens: one `error:` line within seconds, exit 2, no job."""
    uri = f"http://127.0.0.1:{free_port()}"
    start = time.monotonic()
    proc = run_pipeline(["-m", *TINY, f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path}/sw"], cwd=tmp_path,
                        timeout=60)
    elapsed = time.monotonic() - start
    assert proc.returncode == 2, proc.stderr[-3000:]
    assert f"cannot reach the MLflow tracking server at {uri}" in one_error_line(proc)
    assert elapsed < 20, elapsed  # interpreter and imports included; the server check itself waits 3 s at most
    assert not list(tmp_path.rglob(".hydra")) and not list(tmp_path.rglob("*.json"))  # no job folder, no outcome


SERVER_DIES_DURING_FIRST_JOB = """
import os, pathlib, signal, sys, time
import qpp.learn as L
real = L.train
def train(algo, grid, seed, *a, **k):
    result = real(algo, grid, seed, *a, **k)
    os.killpg(int(os.environ["QPP_TEST_SERVER_PGID"]), signal.SIGKILL)  # the server dies before the run is logged
    pathlib.Path(os.environ["QPP_TEST_KILLED_AT"]).write_text(repr(time.time()))
    L.train = real
    return result
L.train = train
from pipelines.train import cli
sys.exit(cli())
"""


@pytest.mark.slow
def test_server_dying_mid_sweep_leaves_no_finished_half_run_and_resumes(tmp_path):
    """The server killed while job 0 trains: the sweep ends non-zero within seconds of the kill, no run is FINISHED;
    with the server back, the same sweep marks the leftover run KILLED and logs one FINISHED run per job."""
    port = free_port()
    uri = f"http://127.0.0.1:{port}"
    args = ["-m", *TINY, f"tracking.uri={uri}"]
    killed_at = tmp_path / "killed_at"
    server = start_mlflow_server(tmp_path, port)
    try:
        proc = run_pipeline([*args, f"hydra.sweep.dir={tmp_path}/sw"], cwd=tmp_path, code=SERVER_DIES_DURING_FIRST_JOB,
                            env={"QPP_TEST_SERVER_PGID": str(server.pid), "QPP_TEST_KILLED_AT": str(killed_at)})
        elapsed = time.time() - float(killed_at.read_text())  # from the kill: the start-up is not what is promised
        assert proc.returncode != 0 and "2 failed" in proc.stderr, proc.stderr[-3000:]
        assert f"cannot reach the MLflow tracking server at {uri}" in proc.stderr
        assert elapsed < 60, elapsed
    finally:
        stop_mlflow_server(server)
    server = start_mlflow_server(tmp_path, port)
    try:
        assert [r.info.status for r in all_runs(uri, "table2")] == ["RUNNING"]  # left by the dead server, not FINISHED
        again = run_pipeline([*args, f"hydra.sweep.dir={tmp_path}/sw2"], cwd=tmp_path)
        assert again.returncode == 0 and _rsf(again.stderr)[:2] == (2, 0), again.stderr[-3000:]
        status = sorted(r.info.status for r in all_runs(uri, "table2"))
        assert status == ["FINISHED", "FINISHED", "KILLED"]
    finally:
        stop_mlflow_server(server)
        tracking.client.cache_clear()


# --------------------------------------------------------------------------------------------------
# determinism and parallel workers


DET = ["-m", "experiment=table2", "seed=0,1", "train.max_episodes=120"]
"""Four jobs: q and sspfq on env1, seeds 0 and 1."""


@pytest.fixture(scope="module")
def det(tmp_path_factory, _empty_store):
    """DET run serially (into an empty store) and on two joblib workers (into a brand-new store, no file yet);
    and one of its jobs as a single run in its own process."""
    work = tmp_path_factory.mktemp("det")
    out = SimpleNamespace(work=work)
    for name in ("serial", "single"):
        (work / name).mkdir()
        shutil.copyfile(_empty_store, work / name / "mlflow.db")
    for name, extra in (("serial", []), ("joblib2", ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"])):
        uri = f"sqlite:///{work}/{name}/mlflow.db"
        proc = run_pipeline([*DET, f"tracking.uri={uri}", f"hydra.sweep.dir={work}/{name}-sweep", *extra], cwd=work)
        assert proc.returncode == 0, proc.stderr[-3000:]
        setattr(out, name, SimpleNamespace(uri=uri, proc=proc, runs=all_runs(uri, "table2")))
    single = f"sqlite:///{work}/single/mlflow.db"
    proc = run_pipeline(["experiment=table2", "algorithm=sspfq", "map=env1", "seed=1", "train.max_episodes=120",
                         f"tracking.uri={single}", f"hydra.run.dir={work}/single-run"], cwd=work)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out.single = SimpleNamespace(uri=single, dir=work / "single-run", runs=all_runs(single, "table2"))
    return out


def test_same_config_in_two_processes_is_bit_identical(det):
    """One config run alone in its own process equals its job of the serial sweep: summary metrics, episodes.csv
    and q_table.npy byte for byte, and the job folder's episodes.csv too."""
    (run,) = det.single.runs
    key = run.data.tags["qpp.run_key"]
    assert fingerprints([run])[key] == fingerprints(det.serial.runs)[key]
    (job_csv,) = [p for p in (det.work / "serial-sweep").glob("*_sspfq_env1_s1/episodes.csv")]
    assert sha(det.single.dir / "episodes.csv") == sha(job_csv) == fingerprints([run])[key]["episodes.csv"]


def test_joblib_workers_give_bit_identical_runs_to_serial(det):
    """The four jobs on two joblib workers log exactly the serial sweep's summaries, episodes.csv and Q tables."""
    serial, parallel = fingerprints(det.serial.runs), fingerprints(det.joblib2.runs)
    assert len(serial) == 4 and parallel == serial


def _assert_nothing_lost(uri: str, n_jobs: int) -> None:
    from mlflow.entities import ViewType

    c = tracking.client(uri)
    exps = {e.name: e.experiment_id for e in c.search_experiments(view_type=ViewType.ALL)}
    assert set(exps) == {"Default", "table2"}
    assert c.search_runs([exps["Default"]], run_view_type=ViewType.ALL) == []
    runs = c.search_runs([exps["table2"]], run_view_type=ViewType.ALL)
    assert len(runs) == n_jobs and {r.info.status for r in runs} == {"FINISHED"}
    assert len({r.data.tags["qpp.run_key"] for r in runs}) == n_jobs


def test_two_joblib_workers_into_a_new_store_lose_nothing(det):
    """Two workers into a brand-new SQLite store: 4 jobs, 4 FINISHED runs in table2, none in Default."""
    _assert_nothing_lost(det.joblib2.uri, 4)
    assert _rsf(det.joblib2.proc.stderr) == (4, 0, 0)


@pytest.mark.slow
def test_four_joblib_workers_into_a_new_store_lose_nothing_and_equal_serial(det, tmp_path):
    """Four workers, eight jobs, a brand-new store: 8 FINISHED runs in table2, none in Default, and the four
    jobs shared with the serial sweep bit-identical to it."""
    uri = f"sqlite:///{tmp_path}/new/mlflow.db"
    proc = run_pipeline(["-m", "experiment=table2", "seed=0,1,2,3", "train.max_episodes=120", f"tracking.uri={uri}",
                         f"hydra.sweep.dir={tmp_path}/sw", "hydra/launcher=joblib", "hydra.launcher.n_jobs=4"],
                        cwd=tmp_path, timeout=600)
    assert proc.returncode == 0 and _rsf(proc.stderr)[:2] == (8, 0), proc.stderr[-3000:]
    _assert_nothing_lost(uri, 8)
    four = fingerprints(all_runs(uri, "table2"))
    serial = fingerprints(det.serial.runs)
    assert {k: four[k] for k in serial} == serial


SLOW_SECOND_JOB = """
import sys, time
import qpp.learn as L
real, calls = L.train, [0]
def train(*a, **k):
    calls[0] += 1
    if calls[0] == 2:  # the second job hangs (RUNNING in the store) until the test kills the sweep
        time.sleep(600)
    return real(*a, **k)
L.train = train
from pipelines.train import cli
sys.exit(cli())
"""


@pytest.mark.slow
def test_runs_before_and_after_a_resume_are_bit_identical_to_an_uninterrupted_sweep(det, tmp_path, tmp_store):
    """SIGKILL a sweep during its second job, start it again: the run finished before the kill and the three
    finished after the restart equal the uninterrupted serial sweep byte for byte."""
    uri = tmp_store  # the schema exists: polling the store never races its creation
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}
    env.pop("HYDRA_FULL_ERROR", None)
    proc = subprocess.Popen([sys.executable, "-c", SLOW_SECOND_JOB, *DET, f"tracking.uri={uri}",
                             f"hydra.sweep.dir={tmp_path}/a"], cwd=tmp_path, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 600  # a safety net: the loops wait for the store's states
    marker = tmp_path / "a" / ".qpp_jobs" / "0.json"  # the first job is done
    while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    running = []
    while not running and proc.poll() is None and time.monotonic() < deadline:
        running = [r for r in all_runs(uri, "table2") if r.info.status == "RUNNING"]
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    before = [r for r in all_runs(uri, "table2") if r.info.status == "FINISHED"]
    assert len(running) == 1 and len(before) == 1
    again = run_pipeline([*DET, f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path}/b"], cwd=tmp_path)
    assert again.returncode == 0 and _rsf(again.stderr)[:2] == (3, 1), again.stderr[-3000:]
    after = [r for r in all_runs(uri, "table2") if r.info.status == "FINISHED"]
    assert before[0].info.run_id in {r.info.run_id for r in after}
    assert fingerprints(after) == fingerprints(det.serial.runs)
