"""No password in any file or line: ``tracking.uri``'s credentials leave the command line before Hydra parses it,
in every spelling (Hydra's quotes, percent-escapes, a password holding ``/``, ``@`` or ``:``), for the report as for
training, also for a sweep killed at its first job; every error line is scrubbed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import free_port
from qpp import tracking

SECRET = "se/cr@t:pw"
"""A password holding a slash, an at sign and a colon."""


def _files_holding(root: Path, secret: str) -> list[Path]:
    return [p for p in root.rglob("*") if p.is_file() and secret.encode() in p.read_bytes()]


@pytest.fixture
def clean_env(monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_USERNAME", raising=False)
    monkeypatch.delenv("MLFLOW_TRACKING_PASSWORD", raising=False)


@pytest.mark.parametrize("arg,kept", [
    (f"tracking.uri=http://alice:{SECRET}@127.0.0.1:5000", "tracking.uri=http://127.0.0.1:5000"),
    (f"tracking.uri='http://alice:{SECRET}@127.0.0.1:5000'", "tracking.uri='http://127.0.0.1:5000'"),
    (f'tracking.uri="https://alice:{SECRET}@host:1/x"', 'tracking.uri="https://host:1/x"'),
    (f"+tracking.uri=http://alice:{SECRET}@h:1", "+tracking.uri=http://h:1"),
    ("++tracking.uri=HTTP://al%69ce:se%2Fcr%40t%3Apw@h:1", "++tracking.uri=HTTP://h:1"),
])
def test_credentials_in_every_spelling_leave_the_command_line_for_the_environment(clean_env, arg, kept):
    """Quoted, +/++, upper-case scheme, percent-escaped: the argument keeps the URI only, the environment holds
    user and password decoded."""
    assert tracking.take_credentials(["-m", arg, "seed=1"]) == ["-m", kept, "seed=1"]
    assert os.environ["MLFLOW_TRACKING_USERNAME"] == "alice" and os.environ["MLFLOW_TRACKING_PASSWORD"] == SECRET


def test_uris_without_credentials_and_sqlite_paths_with_an_at_sign_are_left_as_typed(clean_env):
    args = ["tracking.uri=http://h:5", "tracking.uri=sqlite:////tmp/a@b/x.db", "tracking.uri=http://h1,http://h2",
            "map.name=a@b"]
    assert tracking.take_credentials(args) == args
    assert "MLFLOW_TRACKING_PASSWORD" not in os.environ


@pytest.mark.parametrize("arg", [f"tracking.uri=http://a:{SECRET}@h1,http://a:x@h2",
                                 f"tracking.uri=choice(http://a:{SECRET}@h1)",
                                 f"tracking.uri=postgresql://u:{SECRET}@db:5432/mlflow"])
def test_a_password_that_cannot_leave_the_uri_is_refused_without_naming_it(clean_env, arg):
    with pytest.raises(tracking.TrackingError) as info:
        tracking.take_credentials([arg])
    assert SECRET not in str(info.value) and "se/cr" not in str(info.value) and "\n" not in str(info.value)


def test_scrub_removes_a_password_holding_slash_at_and_colon():
    text = f"cannot reach 'http://alice:{SECRET}@127.0.0.1:9' (x); https://bob:a/b@h/p and sqlite:////tmp/a@b/m.db"
    assert tracking.scrub(text) == "cannot reach 'http://127.0.0.1:9' (x); https://h/p and sqlite:////tmp/a@b/m.db"


def _run(module_args, cwd, code=None):
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}
    for var in ("HYDRA_FULL_ERROR", "QPP_PROGRESS", "QPP_ARGV", "MLFLOW_TRACKING_USERNAME", "MLFLOW_TRACKING_PASSWORD"):
        env.pop(var, None)
    head = [sys.executable, "-c", code] if code else [sys.executable, "-m"]
    return subprocess.run([*head, *module_args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def test_the_report_with_a_quoted_password_writes_and_prints_it_nowhere(tmp_path):
    """pipelines.report "tracking.uri='http://alice:se/cr@t:pw@127.0.0.1:PORT'" (nothing listening): exit 2, one
    line naming the scrubbed URI; neither its output nor any file Hydra or the report wrote holds the password."""
    port = free_port()
    proc = _run(["pipelines.report", f"tracking.uri='http://alice:{SECRET}@127.0.0.1:{port}'"], tmp_path)
    assert proc.returncode == 2, proc.stderr[-3000:]
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and f"http://127.0.0.1:{port}" in errors[0], proc.stderr[-3000:]
    assert "se/cr" not in proc.stderr + proc.stdout
    assert _files_holding(tmp_path, "se/cr") == []


KILLED_AT_FIRST_JOB = """
import os, sys
from qpp.sweep import callback
callback.SweepCallback.on_multirun_start = lambda self, config, **kw: None  # no store check: no server needed
callback.SweepCallback.on_job_start = lambda self, config, **kw: os._exit(9)  # killed before any scrub
from pipelines.train import cli
sys.exit(cli())
"""
"""A sweep killed the moment its first job starts: Hydra has written multirun.yaml and the job's .hydra/ files,
and nothing of qpp's has run on them."""


def test_a_sweep_killed_at_its_first_job_leaves_no_password_in_hydras_files(tmp_path):
    proc = _run(["-m", "seed=0,1", "train.max_episodes=20", f"tracking.uri='http://alice:{SECRET}@127.0.0.1:9'",
                 f"hydra.sweep.dir={tmp_path / 'sw'}"], tmp_path, code=KILLED_AT_FIRST_JOB)
    assert proc.returncode == 9, proc.stderr[-3000:]
    written = sorted(str(p.relative_to(tmp_path)) for p in (tmp_path / "sw").rglob("*.yaml"))
    assert "sw/multirun.yaml" in written and any(p.endswith(".hydra/config.yaml") for p in written), written
    assert "127.0.0.1:9" in (tmp_path / "sw" / "multirun.yaml").read_text()
    assert _files_holding(tmp_path, "se/cr") == []
