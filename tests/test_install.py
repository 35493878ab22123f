"""An installed qpp (not a checkout) runs: its configs come with it (``pkg://pipelines.conf``), and so do its
maps, its sweeper and every package. The slow test builds a fresh venv and installs the project into it with a
plain, non-editable ``pip install``, then runs a training job and the report from a folder outside the checkout.
"""

from __future__ import annotations

import os
import shutil
import sqlite3
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _declared() -> tuple[set[str], dict[str, str]]:
    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    return set(tool["packages"]), dict(tool.get("package-dir", {}))


def _folder(package: str, mapped: dict[str, str]) -> Path:
    """A package's folder, through the package-dir mapping of it or of its nearest mapped parent."""
    parts = package.split(".")
    for n in range(len(parts), 0, -1):
        head = ".".join(parts[:n])
        if head in mapped:
            return ROOT / mapped[head] / Path(*parts[n:])
    return ROOT / Path(*parts)


def test_every_package_of_the_checkout_is_installed():
    """pyproject.toml lists every package of qpp/ and pipelines/ (a package left out is missing from a
    non-editable install only), and conf/ is installed as the package pipelines.conf with its YAML files."""
    packages, mapped = _declared()
    names = {folder: name for name, folder in mapped.items()}
    folders = {"/".join(p.parent.relative_to(ROOT).parts) for d in ("qpp", "pipelines", "conf")
               for p in (ROOT / d).rglob("__init__.py") if "__pycache__" not in p.parts}
    assert {names.get(f, f.replace("/", ".")) for f in folders} <= packages  # and data-only folders (maps)
    assert all(_folder(p, mapped).is_dir() for p in packages)
    assert mapped["pipelines.conf"] == "conf" and (ROOT / "conf" / "__init__.py").is_file()


def test_every_folder_of_conf_is_a_declared_package_with_its_yaml():
    """Each folder of conf/ is a package of pyproject.toml with its YAML files as package data: setuptools then
    installs them and prints no "Package would be ignored" box for it (as it does for a folder left out)."""
    packages, mapped = _declared()
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    for folder in sorted({p.parent for p in (ROOT / "conf").rglob("*") if p.is_file() and "__pycache__" not in
                          p.parts} | {d for d in (ROOT / "conf").rglob("*") if d.is_dir() and d.name != "__pycache__"}):
        name = ".".join(["pipelines", *folder.relative_to(ROOT).parts])
        assert name in packages and _folder(name, mapped) == folder, name
        if any(folder.glob("*.yaml")):
            assert data.get(name) == ["*.yaml"], name


@pytest.mark.slow
def test_a_non_editable_install_runs_a_job_and_the_report_outside_the_checkout(tmp_path):
    """``pip install .`` (not -e) into a fresh venv, then ``python -m pipelines.train algorithm=q map=env1`` and
    ``python -m pipelines.report`` in an empty folder outside the checkout, into a temporary SQLite store:
    both exit 0, the run is FINISHED with its job files, the report is written, and the configs came from the
    installed package, not from the checkout."""
    src = tmp_path / "src"  # the tracked files only: what a clone holds, and no build/ left in the checkout
    tracked = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z"], capture_output=True, check=True).stdout
    for name in filter(None, tracked.decode().split("\0")):
        if (ROOT / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, src / name)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    python = str(venv / "bin" / "python")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "HYDRA_FULL_ERROR", "QPP_ARGV", "VIRTUAL_ENV")}
    env.update(MLFLOW_DISABLE_TELEMETRY="true", QPP_PROGRESS="0")
    pip = subprocess.run([python, "-m", "pip", "install", "--quiet", str(src)], env=env, capture_output=True,
                         text=True, timeout=2400)
    assert pip.returncode == 0, pip.stderr[-3000:]
    assert "Package would be ignored" not in pip.stdout + pip.stderr  # setuptools' box for an undeclared folder

    work = tmp_path / "work"
    work.mkdir()
    where = subprocess.run([python, "-c", "import pipelines.cli as c, qpp; print(c.config_path()); print(qpp.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True, timeout=120)
    assert where.returncode == 0, where.stderr[-2000:]
    path, module = where.stdout.split()
    assert path == "pkg://pipelines.conf" and str(venv) in module

    store = tmp_path / "store" / "mlflow.db"
    uri = f"tracking.uri=sqlite:///{store}"
    train = subprocess.run([python, "-m", "pipelines.train", "algorithm=q", "map=env1", uri], cwd=work, env=env,
                           capture_output=True, text=True, timeout=900)
    assert train.returncode == 0, train.stderr[-3000:]
    (summary,) = (work / "outputs" / "runs").glob("*/summary.json")
    assert (summary.parent / "episodes.csv").is_file()
    with sqlite3.connect(store) as con:
        assert con.execute("SELECT status FROM runs").fetchall() == [("FINISHED",)]

    report = subprocess.run([python, "-m", "pipelines.report", uri, f"report.out={tmp_path / 'report'}"], cwd=work,
                            env=env, capture_output=True, text=True, timeout=900)
    assert report.returncode == 0, report.stderr[-3000:]
    assert (tmp_path / "report" / "REPORT.md").is_file() and "report: " in report.stderr

    # the library's own CLI finds the app's configs through the installed package too (pkg://pipelines.conf)
    solve = subprocess.run([python, "-m", "pipelines.maps", "solve", "env1"], cwd=work, env=env, capture_output=True,
                           text=True, timeout=900)
    assert solve.returncode == 0 and "the optimal policy reaches the goal in 38 moves" in solve.stdout, solve.stderr
