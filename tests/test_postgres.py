"""The cluster-grade store end to end: a sweep through an MLflow server on PostgreSQL.

Slow: it initialises a PostgreSQL cluster and starts PostgreSQL and an MLflow server (`pipelines.pg_server`),
then sweeps table1 on two joblib workers through it and into SQLite. Needs Debian's postgresql package and
psycopg2 (`.ci/run` installs both when they are missing).
"""

from __future__ import annotations

import re
import shutil
import tempfile
from pathlib import Path

import pandas as pd
import pytest
from conftest import free_port, run_pipeline, sweep_done

from qpp import tracking

pytestmark = pytest.mark.slow

REPORT = "import sys; from pipelines.report import cli; sys.exit(cli())"
"""``python -m pipelines.report`` through run_pipeline's ``python -c``."""

SWEEP = ["-m", "experiment=table1", "seed=0,1,2", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]


def _postgres_missing() -> str | None:
    from qpp.tracking import pg_server

    try:
        pg_server.pg_bin("initdb")
        import psycopg2  # noqa: F401
    except (pg_server.ServerError, ImportError) as e:
        return str(e)
    return None


@pytest.fixture(scope="module")
def pg():
    """A PostgreSQL-backed MLflow server in a fresh folder (readable by the postgres user), stopped at the end."""
    from qpp.tracking import pg_server

    missing = _postgres_missing()
    if missing:
        pytest.fail(f"PostgreSQL is not installed here ({missing}); .ci/run installs it")
    folder = Path(tempfile.mkdtemp(prefix="qpp-pg-"))
    folder.chmod(0o755)
    port, pg_port = free_port(), free_port()
    try:
        uri = pg_server.start(folder / "srv", port=port, pg_port=pg_port, workers=2)
        yield uri, folder
    finally:
        pg_server.stop(folder / "srv")
        shutil.rmtree(folder, ignore_errors=True)


def _normalised(report: Path) -> str:
    """REPORT.md without what differs between two stores of the same runs: the store's URI, the date, the run
    ids, and wall times (the columns "train s" and "mean train s", the only non-deterministic numbers)."""
    text = report.read_text()
    text = re.sub(r"(sqlite|http)://[^\s`]+", "URI", text)
    text = re.sub(r"report\.out=\S+", "report.out=OUT", text)
    text = re.sub(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", "DATE", text)
    text = re.sub(r"\b[0-9a-f]{32}\b", "RUN", text)
    lines, col = [], None
    for line in text.splitlines():
        cells = line.strip().strip("|").split("|") if line.startswith("|") else None
        if cells is None:
            col = None
        elif any(c.strip().endswith("train s") for c in cells):
            col = next(i for i, c in enumerate(cells) if c.strip().endswith("train s"))
        elif col is not None and len(cells) > col and not set(cells[col].strip()) <= set("-: "):
            cells[col] = " T "
            line = "|".join(cells)
        lines.append(line)
    return "\n".join(lines)


def test_sweep_through_postgres_one_finished_run_per_job_rerun_skips_and_report_equals_sqlite(pg, tmp_path):
    """2 joblib workers sweep table1 (3 seeds) through the PostgreSQL-backed server: one FINISHED run per job,
    a rerun skips them all, and the report from that store equals the one from the same sweep into SQLite in
    every number (tables as CSV, and REPORT.md but for wall times, URIs and the date)."""
    uri, _ = pg
    proc = run_pipeline([*SWEEP, "tracking=postgres", f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path / 'pg'}"],
                        cwd=tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    c = tracking.client(uri)
    runs = c.search_runs([c.get_experiment_by_name("table1").experiment_id])
    assert len(runs) == 6 and {r.info.status for r in runs} == {"FINISHED"}
    assert len({r.data.tags["qpp.run_key"] for r in runs}) == 6
    assert sorted((r.data.tags["qpp.preset"], r.data.tags["qpp.seed"]) for r in runs) == sorted(
        (p, str(s)) for p in ("q", "q_pathnum") for s in range(3))
    again = run_pipeline([*SWEEP, "tracking=postgres", f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path / 'pg2'}"],
                         cwd=tmp_path, timeout=900)
    counts = sweep_done(again.stderr)
    assert again.returncode == 0 and (counts["run"], counts["skipped"]) == (0, 6), again.stderr[-3000:]
    assert len(c.search_runs([c.get_experiment_by_name("table1").experiment_id])) == 6

    sqlite = f"sqlite:///{tmp_path}/lite.db"
    lite = run_pipeline([*SWEEP, f"tracking.uri={sqlite}", f"hydra.sweep.dir={tmp_path / 'lite'}"], cwd=tmp_path,
                        timeout=900)
    assert lite.returncode == 0, lite.stderr[-3000:]
    out = {}
    for name, store in (("pg", uri), ("lite", sqlite)):
        rep = run_pipeline([f"tracking.uri={store}", f"report.out={tmp_path / ('rep-' + name)}",
                            "report.bootstrap=500"], cwd=tmp_path, timeout=900, code=REPORT)
        assert rep.returncode == 0, rep.stderr[-3000:]
        out[name] = tmp_path / f"rep-{name}"
    tables = sorted(p.name for p in (out["pg"] / "tables").glob("*.csv"))
    assert tables and tables == sorted(p.name for p in (out["lite"] / "tables").glob("*.csv"))
    for name in tables:
        a, b = (pd.read_csv(out[k] / "tables" / name) for k in ("pg", "lite"))
        timed = [col for col in a.columns if "seconds" in col]
        pd.testing.assert_frame_equal(a.drop(columns=timed), b.drop(columns=timed))
    assert _normalised(out["pg"] / "REPORT.md") == _normalised(out["lite"] / "REPORT.md")
