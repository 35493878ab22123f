"""Where the report writes: its own folder by default, reports/ only when
asked, never a folder it does not own, and never a fuller report replaced by a partial one by surprise."""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import shutil  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from conftest import compose_config  # noqa: E402
from qpp.report import ReportError, build_report  # noqa: E402
from qpp.report.owner import MARKER  # noqa: E402
from test_report import run_report, synthetic  # noqa: E402

import pandas as pd  # noqa: E402

COMMITTED = Path(__file__).resolve().parent.parent / "reports" / "REPORT.md"


def _two_tables():
    return pd.concat([synthetic("table1", {"q": [10, 12, 14], "q_pathnum": [8, 9, 11]}),
                      synthetic("table2", {"q": [10, 12, 14], "sspfq": [3, 4, 5]})], ignore_index=True)


def test_the_report_writes_its_marker_and_replaces_only_its_own_folders(tmp_path):
    out = tmp_path / "mine"
    build_report(_two_tables(), out, bootstrap=50)
    assert (out / MARKER).is_file()
    build_report(_two_tables(), out, bootstrap=50)  # its own folder: replaced
    project = tmp_path / "project"
    project.mkdir()
    (project / "mlflow.db").write_bytes(b"live store")
    with pytest.raises(ReportError, match=r"holds files that are not a report's \(mlflow.db\)") as info:
        build_report(_two_tables(), project, bootstrap=50)
    assert "\n" not in str(info.value)
    assert sorted(p.name for p in project.iterdir()) == ["mlflow.db"]


def test_the_current_folder_and_its_parents_are_refused(tmp_path, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    for out in (Path("."), work, tmp_path):
        with pytest.raises(ReportError, match="refusing to replace the current folder"):
            build_report(_two_tables(), out, bootstrap=50)
    assert list(work.iterdir()) == []


def test_a_partial_report_does_not_replace_a_fuller_one_unless_forced(tmp_path):
    out = tmp_path / "reports"
    build_report(_two_tables(), out, bootstrap=50)
    before = (out / "REPORT.md").read_bytes()
    with pytest.raises(ReportError, match=r"would not \(Table 2: [^)]*\).*report.force=true"):
        build_report(synthetic("table1", {"q": [10, 12], "q_pathnum": [8, 9]}), out, bootstrap=50)
    assert (out / "REPORT.md").read_bytes() == before
    report = build_report(synthetic("table1", {"q": [10, 12], "q_pathnum": [8, 9]}), out, bootstrap=50, force=True)
    assert "table2" in report.missing and (out / "REPORT.md").read_bytes() != before


def test_the_committed_report_without_a_marker_is_owned_and_kept_from_a_partial_one(tmp_path):
    """The committed REPORT.md (written before markers existed): a Table 1 report would lose Tables 2-4 and more."""
    out = tmp_path / "reports"
    out.mkdir()
    shutil.copyfile(COMMITTED, out / "REPORT.md")
    with pytest.raises(ReportError) as info:
        build_report(synthetic("table1", {"q": [10, 12], "q_pathnum": [8, 9]}), out, bootstrap=50)
    message = str(info.value)
    for lost in ("Table 2:", "Table 3:", "Table 4:", "Ablations"):
        assert lost in message
    assert "Table 1:" not in message
    assert (out / "REPORT.md").read_bytes() == COMMITTED.read_bytes()


def test_the_cli_writes_a_folder_of_its_own_by_default_and_refuses_report_out_dot(tmp_path):
    from qpp.run import run_job

    uri = f"sqlite:///{tmp_path}/mlflow.db"
    cfg = compose_config(["experiment=table1", "algorithm=q", "seed=0", "train.max_episodes=20", f"tracking.uri={uri}"])
    assert run_job(cfg, show_progress=False)["status"] == "FINISHED"
    before = sorted(p.name for p in tmp_path.iterdir())
    proc = run_report([f"tracking.uri={uri}", "report.out=.", "report.bootstrap=50"], cwd=tmp_path)
    assert proc.returncode == 2 and proc.stderr.strip().splitlines()[-1].startswith("error: report.out=")
    assert "Traceback" not in proc.stderr
    proc = run_report([f"tracking.uri={uri}", "report.bootstrap=50"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith(f"report: {tmp_path}/outputs/report/") and line.split()[1].endswith("/REPORT.md")
    assert Path(line.split()[1]).is_file()
    assert not (tmp_path / "reports").exists()
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "outputs") == before


def test_reproduce_passes_report_out_reports_and_keeps_a_fuller_report(monkeypatch, capsys):
    """pipelines.reproduce asks for reports/ (Hydra's files of that try in a temporary folder); refused (a fresh
    clone's partial store), it says why in a note, not an error: line, and writes its own folder."""
    import subprocess
    from types import SimpleNamespace

    from pipelines import reproduce

    calls = []
    refusal = ("error: not replacing the report in /x/reports: it has results that this one would not (Table 2: "
               "T2); write elsewhere (report.out=...), or add report.force=true to replace it\n")

    def fake_run(cmd, **kwargs):
        calls.append([a for a in cmd[3:] if not a.startswith("hydra.run.dir=")])
        if any(a.startswith("report.out=") for a in cmd) and "report.force=true" not in cmd:
            assert any(a.startswith("hydra.run.dir=") for a in cmd)
            return SimpleNamespace(returncode=2, stderr=refusal)
        return SimpleNamespace(returncode=0, stderr="report: /x/outputs/report/t/REPORT.md (2 figures)\n")

    monkeypatch.setattr(subprocess, "run", fake_run)
    assert reproduce.report("reports", False) == (0, Path("/x/outputs/report/t/REPORT.md"))
    assert calls == [["report.out=reports"], []]
    out, err = capsys.readouterr()
    assert "reports/ kept: it has results that this one would not (Table 2: T2); writing this report" in out
    assert not [line for line in (out + err).splitlines() if line.startswith("error:")]
    calls.clear()
    reproduce.report("reports", True)
    assert calls == [["report.out=reports", "report.force=true"]]
