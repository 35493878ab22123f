"""Shared fixtures and helpers: a temporary MLflow store, a Hydra compose helper on the project's conf/ folder,
and the subprocess and store helpers of the pipeline and reliability tests."""

from __future__ import annotations

import atexit
import os
import shutil
import signal
import socket
import subprocess
import time
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

from qpp import tracking

DEFAULT_STORE = Path(tempfile.mkdtemp(prefix="qpp-tests-")) / "mlflow.db"
"""What ``tracking.uri: null`` means in the tests and the entry points they start: never the checkout's store."""
atexit.register(shutil.rmtree, DEFAULT_STORE.parent, True)
tracking.configure_environment(default_store=DEFAULT_STORE)  # before MLflow is imported: telemetry off

CI_DEADLINE = "QPP_CI_DEADLINE"
"""Environment variable: the Unix time by which CI must be done (`.ci/run` sets it). A slow test that would start
with less than `CI_MARGIN_S` seconds left is skipped, saying so: CI runs the slow suite as far as its time allows,
and the summary counts what it left out. Unset (make test-slow, a developer's run): every slow test runs."""
CI_MARGIN_S = 15 * 60
"""Time a slow test may need at most on CI's 2 cores (the SLURM tests take up to ~10 min there)."""


def pytest_runtest_setup(item: pytest.Item) -> None:
    """Skip a slow test that CI's time budget (`CI_DEADLINE`) can no longer afford."""
    deadline = os.environ.get(CI_DEADLINE)
    if deadline and item.get_closest_marker("slow") is not None:
        left = float(deadline) - time.time()
        if left < CI_MARGIN_S:
            pytest.skip(f"CI time budget: {max(left, 0) / 60:.0f} min left of {CI_DEADLINE}, a slow test may need "
                        f"{CI_MARGIN_S // 60} min")


@pytest.fixture(scope="session", autouse=True)
def _fresh_kernel_cache() -> None:
    """numba's cache of qpp.learn refreshed for today's sources before any test calls a kernel directly."""
    from qpp.learn import cache

    cache.refresh()


CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
"""The project's conf/ folder."""


@pytest.fixture(scope="session")
def _empty_store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An SQLite file with MLflow's schema, created once per session (a new schema takes ~1.5 s)."""
    from qpp import tracking

    path = tmp_path_factory.mktemp("template") / "mlflow.db"
    tracking.client("sqlite:///" + str(path)).search_experiments()
    return path


@pytest.fixture
def tmp_store(tmp_path: Path, _empty_store: Path) -> str:
    """An absolute ``sqlite:///`` tracking URI of a fresh, empty store in the test's tmp folder."""
    import shutil

    path = tmp_path / "store" / "mlflow.db"
    path.parent.mkdir(parents=True)
    shutil.copyfile(_empty_store, path)
    return "sqlite:///" + str(path)


def compose_config(overrides: Sequence[str] = (), return_hydra_config: bool = False):
    """The primary config composed with Hydra's compose API and `overrides` (schemas registered)."""
    from hydra import compose, initialize_config_dir

    from qpp.config import register_configs

    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides), return_hydra_config=return_hydra_config)


@pytest.fixture
def compose() -> Callable[..., object]:
    """`compose_config` as a fixture: ``compose(["algorithm=sspfq", "seed=3"])``."""
    return compose_config


# ------------------------------------------------------------------------------------------------
# helpers shared by the pipeline and reliability tests


def run_pipeline(args, cwd, code=None, timeout=300, env=None) -> subprocess.CompletedProcess:
    """``python -m pipelines.train ARGS`` (or ``python -c CODE ARGS``) in `cwd`, output captured."""
    full_env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", **(env or {})}
    for var in ("HYDRA_FULL_ERROR", "QPP_PROGRESS", "QPP_ARGV"):
        full_env.pop(var, None)
    head = [sys.executable, "-m", "pipelines.train"] if code is None else [sys.executable, "-c", code]
    return subprocess.run([*head, *args], cwd=cwd, env=full_env, capture_output=True, text=True, timeout=timeout)


def all_runs(uri: str, experiment: str | None = None) -> list:
    """Every run (any status) of the store, or of one experiment; [] when the store does not exist."""
    path = tracking.sqlite_path(uri)
    if path is not None and not path.exists():
        return []
    from mlflow.entities import ViewType

    c = tracking.client(uri)
    exps = [e for e in c.search_experiments(view_type=ViewType.ALL) if experiment in (None, e.name)]
    if not exps:
        return []
    return c.search_runs([e.experiment_id for e in exps], run_view_type=ViewType.ALL, max_results=10000)


def by_preset(runs) -> dict:
    return {r.data.tags["qpp.preset"]: r for r in runs}


def artifact_dir(run) -> Path:
    return Path(run.info.artifact_uri.removeprefix("file://"))


def free_port() -> int:
    """A free TCP port on 127.0.0.1."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_mlflow_server(tmp_path: Path, port: int) -> subprocess.Popen:
    """An `mlflow server` on 127.0.0.1:`port` with its store in `tmp_path`, returned once /health answers."""
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"}
    server = subprocess.Popen(
        [str(Path(sys.executable).parent / "mlflow"), "server", "--host", "127.0.0.1", "--port", str(port),
         "--backend-store-uri", f"sqlite:///{tmp_path}/server.db", "--artifacts-destination",
         str(tmp_path / "server-artifacts"), "--workers", "1"],
        cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    import requests

    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            if requests.get(f"http://127.0.0.1:{port}/health", timeout=1).status_code == 200:
                return server
        except requests.RequestException:
            pass
        assert server.poll() is None, "mlflow server exited"
        time.sleep(0.5)
    raise AssertionError("mlflow server did not start")


def stop_mlflow_server(server: subprocess.Popen) -> None:
    """SIGTERM the server's process group, SIGKILL if it is still there after 20 s."""
    try:
        os.killpg(server.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        server.wait(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(server.pid, signal.SIGKILL)
        server.wait()


def sweep_done(stderr: str) -> dict[str, int]:
    """The counts of a sweep's closing line (``qpp sweep done: N jobs: R run, S skipped (...), F failed``, or ``qpp
    sweep stopped: ...``), not of its progress lines (which a loaded machine prints before it, with the same words)."""
    import re

    line = [x for x in stderr.splitlines() if re.match(r"qpp sweep (done|stopped):", x)]
    assert len(line) == 1, stderr[-3000:]
    counts = {k: int(re.search(rf"(\d+) {k}", line[0]).group(1)) for k in ("run", "skipped", "failed")}
    counts["jobs"] = int(re.search(r"(\d+) jobs", line[0]).group(1))
    return counts
