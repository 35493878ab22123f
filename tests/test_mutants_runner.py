"""The mutant runner (`make mutants`, tests/mutants.py) on a throwaway git project: it kills, reports and
restores; Ctrl-C, SIGTERM and SIGKILL mid-mutant leave (or let --restore leave) the tree clean; a stale
mutant fails before anything is touched; and the real list is in step with the sources."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

RUNNER = Path(__file__).resolve().parent / "mutants.py"
CALC = "def add(a, b):\n    return a + b\n\n\ndef half(x):\n    return x / 2  # the comment\n"


def load_runner():
    spec = importlib.util.spec_from_file_location("qpp_mutants", RUNNER)
    module = importlib.util.module_from_spec(spec)
    sys.modules["qpp_mutants"] = module
    spec.loader.exec_module(module)
    return module


def git(root: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(root), *args], check=True, capture_output=True, text=True).stdout


@pytest.fixture
def project(tmp_path: Path) -> Path:
    """A tiny committed project: pkg/calc.py, a test that checks it, and a test that waits (to interrupt) after
    writing its pid to $MUTANT_MARKER."""
    root = tmp_path / "project"
    (root / "pkg").mkdir(parents=True)
    (root / "tests").mkdir()
    (root / "pkg" / "__init__.py").write_text("")
    (root / "pkg" / "calc.py").write_text(CALC)
    (root / "tests" / "test_calc.py").write_text(
        "from pkg.calc import add\n\n\ndef test_add():\n    assert add(2, 3) == 5\n")
    (root / "tests" / "test_wait.py").write_text(  # the marker appears with its pid in it (written, then renamed)
        "import os, pathlib, time\n\n\ndef test_wait():\n"
        "    marker = pathlib.Path(os.environ['MUTANT_MARKER'])\n"
        "    part = marker.with_name(marker.name + '.part')\n"
        "    part.write_text(str(os.getpid()))\n    part.replace(marker)\n    time.sleep(120)\n")
    (root / ".gitignore").write_text("__pycache__/\n")
    git(root, "init", "-q")
    git(root, "add", ".")
    git(root, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "fake project")
    return root


def write_spec(root: Path, mutants: list[dict], tests: dict, golden: str | None = None) -> Path:
    path = root.parent / "spec.json"
    path.write_text(json.dumps({"mutants": mutants, "tests": tests, **({"golden": golden} if golden else {})}))
    return path


LIGHT = {**os.environ, "PYTEST_DISABLE_PLUGIN_AUTOLOAD": "1"}
"""The fake project's tests need no plugins: its pytest processes start faster without them."""


def run_runner(root: Path, spec: Path, *args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    """The runner on the fake project; the timeout is a safety net only (each step waits for its process)."""
    return subprocess.run([sys.executable, str(RUNNER), "--root", str(root), "--spec", str(spec), *args],
                          capture_output=True, text=True, timeout=600, env={**LIGHT, **(env or {})})


SUB = {"id": "sub", "file": "pkg/calc.py", "old": "return a + b", "new": "return a - b", "what": "adds by subtracting"}
HALF = {"id": "half", "file": "pkg/calc.py", "old": "x / 2", "new": "x / 3", "what": "half is a third (no test)"}
COMMENT = {"id": "comment", "file": "pkg/calc.py", "old": "# the comment", "new": "# another comment",
           "what": "a comment", "equivalent": "comments do not run"}


def test_runner_kills_reports_and_restores(project):
    """One killed, one surviving and one equivalent mutant: the table names the killer, the rate counts the
    non-equivalent ones, the exit status says a mutant survived, and the project is byte-for-byte clean."""
    spec = write_spec(project, [SUB, HALF, COMMENT], {"pkg/calc.py": ["tests/test_calc.py"]})
    res = run_runner(project, spec)
    assert res.returncode == 1, res.stderr
    rows = {line.split()[0]: line.split() for line in res.stdout.splitlines()[1:4]}
    assert rows["sub"][2] == "killed" and rows["sub"][4] == "tests/test_calc.py::test_add"
    assert rows["half"][2] == "survived" and rows["comment"][2] == "equiv"
    assert "kill rate: 1/2 non-equivalent mutants killed (50.0%); 1 equivalent" in res.stdout
    assert "not killed: half" in res.stdout
    assert (project / "pkg" / "calc.py").read_text() == CALC
    assert git(project, "status", "--porcelain") == ""
    only = run_runner(project, spec, "--only", "sub")
    assert only.returncode == 0 and "kill rate: 1/1 non-equivalent mutants killed (100.0%)" in only.stdout


def test_parallel_runner_works_on_copies_and_never_touches_the_project(project, tmp_path):
    """--jobs 2: the same verdicts, each mutant applied in a throwaway copy; the project's file is never rewritten
    (same bytes and modification time) and no copy is left behind (in a temporary folder of the test's own, so
    that other runners at work on the machine cannot add or remove copies under its eyes)."""
    (project / "tests" / "test_where.py").write_text(  # where the surviving mutant's tests ran
        "import os, pathlib\n\n\ndef test_where():\n    pathlib.Path(os.environ['MUTANT_MARKER']).write_text(os.getcwd())\n")
    git(project, "add", ".")
    git(project, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "where")
    spec = write_spec(project, [SUB, HALF, COMMENT], {"pkg/calc.py": ["tests/test_calc.py", "tests/test_where.py"]})
    calc = project / "pkg" / "calc.py"
    before = calc.stat().st_mtime_ns
    tmp, marker = tmp_path / "tmp", tmp_path / "where"
    tmp.mkdir()
    res = run_runner(project, spec, "--jobs", "2", env={"TMPDIR": str(tmp), "MUTANT_MARKER": str(marker)})
    assert res.returncode == 1, res.stderr
    table = res.stdout.split("\n\n")[1].splitlines()  # the table in the list's order, after the rows as they came
    assert [line.split()[:3] for line in table[:3]] == [["sub", "pkg/calc.py", "killed"],
                                                        ["half", "pkg/calc.py", "survived"],
                                                        ["comment", "pkg/calc.py", "equiv"]]
    assert "kill rate: 1/2 non-equivalent mutants killed (50.0%); 1 equivalent" in res.stdout
    assert calc.read_text() == CALC and calc.stat().st_mtime_ns == before
    assert git(project, "status", "--porcelain") == ""
    copy = Path(marker.read_text())
    assert copy.parent.parent == tmp and copy.parent.name.startswith("qpp-mutants-")
    assert not copy.exists() and list(tmp.glob("qpp-mutants-*")) == []


def test_a_mutant_only_the_golden_records_catch_is_reported_as_such(project):
    """With golden tests named (run after a mutant's own): a mutant only they fail is 'golden', counted killed,
    and the rate without them is given beside; with --no-golden they are not run and that mutant survives."""
    (project / "tests" / "test_record.py").write_text(
        "from pkg.calc import half\n\n\ndef test_record():\n    assert half(4) == 2\n")
    spec = write_spec(project, [SUB, HALF, COMMENT], {"pkg/calc.py": ["tests/test_calc.py"]},
                      golden="tests/test_record.py")
    res = run_runner(project, spec)
    assert res.returncode == 0, res.stdout + res.stderr
    rows = {line.split()[0]: line.split() for line in res.stdout.splitlines()[1:4]}
    assert rows["sub"][2] == "killed" and rows["sub"][4] == "tests/test_calc.py::test_add"
    assert rows["half"][2] == "golden" and rows["half"][4] == "tests/test_record.py::test_record"
    assert "kill rate: 2/2 non-equivalent mutants killed (100.0%); 1 equivalent" in res.stdout
    assert ("without the golden records: 1/2 non-equivalent mutants killed (50.0%); only tests/test_record.py "
            "caught: half") in res.stdout
    named = run_runner(project, spec, "--no-golden")
    assert named.returncode == 1, named.stdout + named.stderr
    rows = {line.split()[0]: line.split() for line in named.stdout.splitlines()[1:4]}
    assert rows["sub"][2] == "killed" and rows["half"][2] == "survived"
    assert "kill rate: 1/2 non-equivalent mutants killed (50.0%)" in named.stdout
    assert "not killed: half" in named.stdout
    assert (project / "pkg" / "calc.py").read_text() == CALC


def test_a_mutant_whose_text_moved_fails_before_any_change(project):
    """An old text that is not in the file (or twice in it) is an error, exit 2, and nothing is run or changed."""
    moved = {**SUB, "id": "moved", "old": "return a +  b"}
    twice = {**SUB, "id": "twice", "old": "return"}
    spec = write_spec(project, [SUB, moved, twice], {"pkg/calc.py": ["tests/test_calc.py"]})
    res = run_runner(project, spec)
    assert res.returncode == 2 and res.stdout == ""
    assert "error: moved: old text not found in pkg/calc.py" in res.stderr
    assert "error: twice: old text found 2 times in pkg/calc.py" in res.stderr
    assert (project / "pkg" / "calc.py").read_text() == CALC and git(project, "status", "--porcelain") == ""


def start_waiting(project: Path, tmp_path: Path):
    """The runner on a mutant whose test waits; returns (process, marker) once the test runs on the mutant."""
    spec = write_spec(project, [SUB], {"pkg/calc.py": ["tests/test_wait.py"]})
    marker = tmp_path / "marker"
    proc = subprocess.Popen([sys.executable, str(RUNNER), "--root", str(project), "--spec", str(spec)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**LIGHT, "MUTANT_MARKER": str(marker)})
    deadline = time.monotonic() + 300  # a safety net: the loop waits for the marker
    while not marker.exists():
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    assert "return a - b" in (project / "pkg" / "calc.py").read_text()  # the mutant is applied
    return proc, marker


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_runner_restores_the_source(project, tmp_path, signum):
    """Ctrl-C or SIGTERM while a mutant's tests run: the tests are stopped, the source is restored, exit 128+n."""
    proc, marker = start_waiting(project, tmp_path)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum and "source restored" in err
    assert (project / "pkg" / "calc.py").read_text() == CALC
    assert git(project, "status", "--porcelain") == ""
    pid = int(marker.read_text())
    deadline = time.monotonic() + 60
    while not gone(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert gone(pid)


def test_sigkilled_runner_is_undone_by_restore(project, tmp_path):
    """After a SIGKILL (no handler runs) the mutated file and the journal remain; --restore puts the original
    bytes back and removes the journal, and the next run would do so first."""
    proc, marker = start_waiting(project, tmp_path)
    proc.kill()
    proc.communicate(timeout=120)
    os.kill(int(marker.read_text()), signal.SIGKILL)  # the orphaned test process
    runner = load_runner()
    assert (project / runner.JOURNAL).exists() and git(project, "status", "--porcelain") != ""
    res = subprocess.run([sys.executable, str(RUNNER), "--root", str(project), "--restore"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and "restored pkg/calc.py" in res.stdout
    assert (project / "pkg" / "calc.py").read_text() == CALC
    assert git(project, "status", "--porcelain") == ""


def test_the_real_mutant_list_is_in_step_with_the_sources():
    """Every mutant of `make mutants` finds its old text exactly once, and each file has mapped fast tests that
    exist; at least 30 mutants, across the learning kernels, env, planning, maps, chains, stats and the run key."""
    runner = load_runner()
    assert runner.check(runner.MUTANTS, runner.TESTS, runner.ROOT) == []
    assert len([m for m in runner.MUTANTS if not m.equivalent]) >= 30
    files = {m.file for m in runner.MUTANTS}
    for needed in ("qpp/env.py", "qpp/planning.py", "qpp/maps/grid.py", "qpp/maps/search.py",
                   "qpp/learn/chains/reference.py",
                   "qpp/report/stats.py", "qpp/tracking/identity.py"):
        assert needed in files
    assert any(f.startswith("qpp/learn/") for f in files)
    for test_files in runner.TESTS.values():
        assert all((runner.ROOT / f.split("::")[0]).exists() for f in test_files)
    assert (runner.ROOT / runner.GOLDEN).exists()
