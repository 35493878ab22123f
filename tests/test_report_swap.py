"""Replacing a report folder is atomic: a kill at any moment leaves one whole report (the old or the new), and
what a killed report left beside it is put back or removed by the next report. Kills are injected at a named step
in a subprocess (a patched call SIGKILLs its own process), not timed."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest

from qpp.report import ReportError, build_report
from qpp.report import owner
from test_report import synthetic

TESTS = Path(__file__).resolve().parent


def two_tables() -> pd.DataFrame:
    return pd.concat([synthetic("table1", {"q": [10, 12, 14], "q_pathnum": [8, 9, 11]}),
                      synthetic("table2", {"q": [10, 12, 14], "sspfq": [3, 4, 5]})], ignore_index=True)


def killed_report(out: Path, patch: str) -> subprocess.CompletedProcess:
    """build_report of table 2's runs into `out` in a subprocess whose `patch` (Python run after the imports, with
    `owner` and `kill()` at hand) SIGKILLs the process at one step."""
    code = textwrap.dedent(f"""
        import os, signal, sys
        sys.path.insert(0, {str(TESTS)!r})
        from qpp.report import build_report, owner, build
        from test_report import synthetic
        def kill():
            os.kill(os.getpid(), signal.SIGKILL)
        """) + textwrap.dedent(patch) + textwrap.dedent(f"""
        build_report(synthetic("table2", {{"q": [10, 12, 14], "sspfq": [4, 5, 6]}}), {str(out)!r}, bootstrap=20,
                     force=True)
        print("not killed")
        """)
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}
    return subprocess.run([sys.executable, "-c", code], cwd=out.parent, env=env, capture_output=True, text=True,
                          timeout=600)


def beside(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.iterdir() if p.name != out.name)


@pytest.fixture
def whole(tmp_path) -> Path:
    """A report of two tables at tmp_path/reports, its REPORT.md kept to compare."""
    out = tmp_path / "reports"
    build_report(two_tables(), out, bootstrap=20)
    (tmp_path / "expected.md").write_bytes((out / "REPORT.md").read_bytes())
    return out


def test_a_kill_between_the_two_renames_is_undone_by_the_next_report(whole):
    """No exchange call (another file system): the old report set aside, the kill before the new one moves in
    leaves no reports/; the next report puts the old one back first, so it still refuses to lose its sections."""
    proc = killed_report(whole, """
        owner.exchange = lambda a, b: False
        real = os.rename
        def rename(src, dst):
            if ".tmp-" in os.fspath(src):
                kill()
            return real(src, dst)
        os.rename = rename
        """)
    assert proc.returncode == -9, proc.stderr[-3000:]
    assert not whole.exists() and any(".reports.old-" in n for n in beside(whole))
    with pytest.raises(ReportError, match="would not"):
        build_report(synthetic("table1", {"q": [10, 12], "q_pathnum": [8, 9]}), whole, bootstrap=20)
    assert (whole / "REPORT.md").read_bytes() == (whole.parent / "expected.md").read_bytes()
    assert beside(whole) == ["expected.md"]


def test_a_kill_right_after_the_exchange_leaves_the_new_report_whole_and_the_old_one_is_removed_next_time(whole):
    proc = killed_report(whole, """
        real = owner.exchange
        def exchange(a, b):
            assert real(a, b)
            kill()
        owner.exchange = exchange
        """)
    assert proc.returncode == -9, proc.stderr[-3000:]
    text = (whole / "REPORT.md").read_text()
    assert "## Table 2" in text and text != (whole.parent / "expected.md").read_text()
    assert any(".reports.tmp-" in n for n in beside(whole))
    assert owner.recover(whole) is None and beside(whole) == ["expected.md"]


def test_a_kill_while_the_new_report_is_written_leaves_the_old_one_and_its_folder_is_removed_next_time(whole):
    proc = killed_report(whole, """
        real = build._write
        def write(tmp, *args):
            real(tmp, *args)
            kill()
        build._write = write
        """)
    assert proc.returncode == -9, proc.stderr[-3000:]
    assert (whole / "REPORT.md").read_bytes() == (whole.parent / "expected.md").read_bytes()
    assert any(".reports.tmp-" in n for n in beside(whole))
    build_report(two_tables(), whole, bootstrap=20)
    assert beside(whole) == ["expected.md"]


def test_recover_restores_only_a_report_and_removes_only_its_own_leftovers(tmp_path):
    out = tmp_path / "reports"
    (tmp_path / ".reports.old-notareport").mkdir()
    (tmp_path / ".reports.old-notareport" / "x.txt").write_text("mine")
    (tmp_path / ".reports.tmp-file").write_text("a file, not a folder")
    (tmp_path / ".reports.tmp-x y").mkdir()  # not a name qpp makes
    (tmp_path / ".reports.tmp-abc123").mkdir()  # a killed report's half-written folder
    (tmp_path / ".reports.tmp-abc123" / "figures").mkdir()
    assert owner.recover(out) is None and not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".reports.old-notareport", ".reports.tmp-file",
                                                          ".reports.tmp-x y"]


def test_two_folders_are_exchanged_in_one_step(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "f").write_text("a")
    (b / "f").write_text("b")
    assert owner.exchange(a, b) is True
    assert (a / "f").read_text() == "b" and (b / "f").read_text() == "a"
    with pytest.raises(OSError):
        owner.exchange(a, tmp_path / "missing")
