"""Progress that tells the truth: the cold-compile line, the sweep's progress line without a
terminal, and Hydra's launcher lines hidden unless ``-v``. (The launcher lines are checked on real sweeps in
test_pipeline.py: test_tiny_sweep_hides_the_launcher_lines, test_rerunning_the_sweep_skips_every_job.)"""

from __future__ import annotations

import json
import logging
import time

import pytest

import qpp.run as run
import qpp.sweep as sweep


def test_compiling_line_comes_before_a_cold_compile_only(monkeypatch, capsys):
    import qpp.learn
    from qpp.learn import loop

    calls = []
    monkeypatch.setattr(loop, "_WARM", False)
    monkeypatch.setattr(qpp.learn, "warmup", lambda: calls.append(capsys.readouterr().err))
    monkeypatch.setattr(qpp.learn, "kernels_cached", lambda: False)
    run.warm_kernels()
    assert calls == ["compiling kernels (first run only, ~20 s)\n"]  # said before warmup starts
    monkeypatch.setattr(qpp.learn, "kernels_cached", lambda: True)
    run.warm_kernels()
    assert calls[1] == ""  # a warm cache: loaded, nothing said
    monkeypatch.setattr(qpp.learn, "kernels_cached", lambda: False)
    monkeypatch.setattr(loop, "_WARM", True)  # already compiled in this process
    run.warm_kernels()
    assert calls[2] == ""


@pytest.mark.parametrize("counts, done, total, elapsed, line", [
    ({"FINISHED": 2, "SKIPPED": 1}, 3, 10, 30.0,
     "qpp sweep: 3/10 jobs done (2 run, 1 skipped, 0 failed), 30 s so far, ETA 1 min 10 s"),
    ({"FINISHED": 1, "FAILED": 1, "INVALID": 1, "KILLED": 1}, 4, 4, 7261.0,
     "qpp sweep: 4/4 jobs done (1 run, 0 skipped, 3 failed), 2 h 01 min so far"),
    ({"FINISHED": 5}, 5, None, 59.4, "qpp sweep: 5/? jobs done (5 run, 0 skipped, 0 failed), 59 s so far"),
])
def test_progress_line(counts, done, total, elapsed, line):
    assert sweep.progress_line(counts, done, total, elapsed) == line


def test_sweep_progress_without_a_terminal_prints_lines_as_jobs_finish(tmp_path, capsys):
    """The poller reads the jobs' markers (what serial and joblib jobs alike leave) and says k/N."""
    state = sweep.SweepState()
    state.start(tmp_path, 4, show=False)
    try:
        for num, status in enumerate(("FINISHED", "SKIPPED")):
            sweep.write_marker(tmp_path, num, {"status": status, "job": num})
            deadline = time.monotonic() + 20
            while f"{num + 1}/4 jobs done" not in capsys.readouterr().err:
                assert time.monotonic() < deadline, "no progress line"
                time.sleep(0.2)
        err = ""
        sweep.write_marker(tmp_path, 2, {"status": "FAILED", "job": 2})
        deadline = time.monotonic() + 20
        while "3/4" not in err:
            err += capsys.readouterr().err
            assert time.monotonic() < deadline, "no progress line"
            time.sleep(0.2)
        assert "qpp sweep: 3/4 jobs done (1 run, 1 skipped, 1 failed)" in err and "ETA" in err
    finally:
        state.stop()
    assert json.loads((tmp_path / sweep.MARKERS / "2.json").read_text())["status"] == "FAILED"


def test_launcher_info_lines_are_hidden_and_warnings_kept(caplog):
    logger = logging.getLogger(sweep.LAUNCHER_LOGGERS[0])
    try:
        sweep.quiet_launchers(True)
        with caplog.at_level(logging.INFO, logger=logger.name):
            logger.info("Launching 2 jobs locally")
            logger.warning("a real warning")
        assert [r.getMessage() for r in caplog.records] == ["a real warning"]
        caplog.clear()
        sweep.quiet_launchers(False)  # -v
        with caplog.at_level(logging.INFO, logger=logger.name):
            logger.info("Launching 2 jobs locally")
        assert [r.getMessage() for r in caplog.records] == ["Launching 2 jobs locally"]
    finally:
        sweep.quiet_launchers(False)


def test_marker_reader_parses_each_marker_once_and_again_when_it_changes(tmp_path, monkeypatch):
    """The poll's reader gives what read_markers gives (job order, temp files left out), reading a file only
    when it is new or changed."""
    from pathlib import Path

    from qpp.sweep.markers import MarkerReader

    reader = MarkerReader(tmp_path)
    assert reader.read() == []  # no marker folder yet
    for num in (10, 2, 1):
        sweep.write_marker(tmp_path, num, {"status": "FINISHED", "job": num})
    (tmp_path / sweep.MARKERS / ".3.json.tmp").write_text("{half")
    reads = []
    original = Path.read_text

    def counting(self, *a, **k):
        reads.append(self.name)
        return original(self, *a, **k)

    monkeypatch.setattr(Path, "read_text", counting)
    assert [o["job"] for o in reader.read()] == [1, 2, 10] == [o["job"] for o in sweep.read_markers(tmp_path)]
    reads.clear()
    assert [o["job"] for o in reader.read()] == [1, 2, 10] and reads == []
    sweep.write_marker(tmp_path, 2, {"status": "KILLED", "job": 2, "error": "interrupted again"})
    sweep.write_marker(tmp_path, 5, {"status": "SKIPPED", "job": 5})
    assert [(o["job"], o["status"]) for o in reader.read()] == [(1, "FINISHED"), (2, "KILLED"), (5, "SKIPPED"),
                                                                (10, "FINISHED")]
    assert sorted(reads) == ["2.json", "5.json"]
