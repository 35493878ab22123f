"""Golden records of the re-layout: every preset's runs through the real entry point, reduced to what
must never change when the code is moved around.

    python tests/golden.py --write     # record tests/data/golden.json (done once, on main before a refactor)
    python tests/golden.py             # compare today's runs with the record; exit 1 naming every difference

A run is recorded as: its params (but the code version and the store's location), every logged metric's full history (step and value,
exact; timings such as ``train_seconds`` left out), the sha256 of its Q table (``q_table.npy``) and of its decompressed episode records (``episodes.csv.gz``,
and the source phase's for a transfer run). tests/test_golden.py runs the comparison in the fast suite.
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import json
import os
import sqlite3
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from qpp import switches
from qpp.tracking.identity import param_value

ROOT = Path(__file__).resolve().parent.parent
RECORD = ROOT / "tests" / "data" / "golden.json"
PRESETS = sorted(p.stem for p in (ROOT / "conf" / "algorithm").glob("*.yaml"))
"""Every preset of conf/algorithm/ (a record is written for all of them; a preset added since is not compared:
`recorded_presets`)."""

SWEEPS = {
    # every preset on env1, the paper's budget
    "env1": ["map=env1", "seed=0"],
    # every preset on a Moving AI map, 8 moves, one scenario, a short budget (convergence is not the point)
    "room8": ["map=room-32-32-4", "map.moves=8", "train.max_episodes=150", "seed=0"],
    # the transfer path (Table 4) and the alternative readings, criterion and metric switches
    "transfer": ["experiment=table4", "algorithm=q,dyna_q,sspfq", "seed=0"],
    "readings": ["map=env1", "algorithm=sspfq_geo,dyna_sspfq", "algorithm.epsilon.mid=inverse",
                 "convergence.criterion=identical", "seed=2"],
}
IGNORED_PARAMS = ("qpp.version", "tracking.uri", "tracking.artifacts",  # where the store is, not what ran
                  "tracking.figures")  # which pictures a run draws, not what it computes
def _train_defaults() -> dict[str, Any]:
    """{``train.<key>``: its schema default} of every key of `qpp.config.TrainConfig`."""
    from dataclasses import fields

    from qpp.config import TrainConfig

    return {f"train.{f.name}": f.default for f in fields(TrainConfig)}


ADDED_PARAMS = {key: param_value(default) for key, default in {**_train_defaults(), **switches.added_params()}.items()}
"""Config keys that may have been added since the record, with their default: the keys of the switches the record
does not know (`qpp.switches`, at the switch's off value) and every ``train`` key (at the schema's default, e.g. the
limits that scale with the map, null). A run that has one the record lacks, at this value, and is otherwise
identical is the recorded run (at any other value, or missing, it is a difference)."""


def recorded_presets(expected: dict[str, Any]) -> list[str]:
    """The presets of `PRESETS` that the record `expected` names (the runs it can compare)."""
    named = {key.split("/")[1] for key in expected}
    return [p for p in PRESETS if p in named]


def _run_sweeps(folder: Path, presets: list[str]) -> Path:
    store = folder / "mlflow.db"
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", "QPP_PROGRESS": "0"}
    for name, overrides in SWEEPS.items():
        algorithms = [] if any(o.startswith("algorithm=") for o in overrides) else ["algorithm=" + ",".join(presets)]
        cmd = [sys.executable, "-m", "pipelines.train", "-m", *algorithms, *overrides,
               (f"experiment.name=golden_{name}" if any(o.startswith("experiment=") for o in overrides)
                else f"+experiment.name=golden_{name}"),
               f"tracking.uri=sqlite:///{store}", f"tracking.artifacts={folder / 'mlartifacts'}",
               f"hydra.sweep.dir={folder / 'sweeps' / name}"]
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"golden sweep {name} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    return store


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _read(store: Path) -> dict[str, Any]:
    """{experiment/algorithm/map/seed: record} of every FINISHED run in `store`."""
    db = sqlite3.connect(store)
    runs = db.execute(
        "SELECT r.run_uuid, e.name, r.artifact_uri FROM runs r JOIN experiments e USING (experiment_id) "
        "WHERE r.status = 'FINISHED'").fetchall()
    out: dict[str, Any] = {}
    for run_id, experiment, artifact_uri in runs:
        params = dict(db.execute("SELECT key, value FROM params WHERE run_uuid = ?", (run_id,)).fetchall())
        metrics: dict[str, list[list[float]]] = {}
        for key, step, value in db.execute(
                "SELECT key, step, value FROM metrics WHERE run_uuid = ? ORDER BY key, step, timestamp", (run_id,)):
            if not key.endswith("_seconds"):  # timings are not results
                metrics.setdefault(key, []).append([step, value])
        art = Path(artifact_uri.removeprefix("file://"))
        files = {"q_table.npy": _sha((art / "q_table.npy").read_bytes())}
        for name in ("episodes.csv.gz", "source_episodes.csv.gz"):
            if (art / name).is_file():
                files[name] = _sha(gzip.decompress((art / name).read_bytes()))
        name = "/".join((experiment, params["algorithm.name"], params["map.name"], params["seed"]))
        out[name] = {"params": {k: v for k, v in sorted(params.items()) if k not in IGNORED_PARAMS},
                     "metrics": metrics, "files": files}
    return dict(sorted(out.items()))


def record(presets: list[str] | None = None) -> dict[str, Any]:
    """The runs of `SWEEPS` with `presets` (default: every preset), reduced as the record holds them."""
    with tempfile.TemporaryDirectory(prefix="qpp-golden-") as tmp:
        return _read(_run_sweeps(Path(tmp), PRESETS if presets is None else presets))


def differences(expected: dict[str, Any], actual: dict[str, Any], limit: int = 20) -> list[str]:
    """One line per difference between two records (runs missing or extra, params, metric keys and values, files)."""
    lines: list[str] = []
    for name in sorted(set(expected) | set(actual)):
        if name not in actual:
            lines.append(f"{name}: missing")
            continue
        if name not in expected:
            lines.append(f"{name}: not in the record")
            continue
        e, a = expected[name], actual[name]
        for key in sorted((set(e["params"]) | set(a["params"])) - set(IGNORED_PARAMS)):  # the record may hold them
            if key not in e["params"] and key in ADDED_PARAMS and a["params"].get(key) == ADDED_PARAMS[key]:
                continue
            if e["params"].get(key) != a["params"].get(key):
                lines.append(f"{name}: param {key}: {e['params'].get(key)!r} -> {a['params'].get(key)!r}")
        for key in sorted(set(e["metrics"]) | set(a["metrics"])):
            if e["metrics"].get(key) != a["metrics"].get(key):
                lines.append(f"{name}: metric {key} differs")
        for key in sorted(set(e["files"]) | set(a["files"])):
            if e["files"].get(key) != a["files"].get(key):
                lines.append(f"{name}: file {key} differs")
    return lines[:limit] + ([f"... and {len(lines) - limit} more"] if len(lines) > limit else [])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help=f"write {RECORD.relative_to(ROOT)}")
    args = parser.parse_args(argv)
    if args.write:
        actual = record()
        RECORD.parent.mkdir(parents=True, exist_ok=True)
        RECORD.write_text(json.dumps(actual, indent=None, separators=(",", ":"), sort_keys=True) + "\n")
        print(f"{RECORD.relative_to(ROOT)}: {len(actual)} runs")
        return 0
    expected = json.loads(RECORD.read_text())
    actual = record(recorded_presets(expected))
    lines = differences(expected, actual)
    print("\n".join(lines) or f"{len(actual)} runs identical to {RECORD.relative_to(ROOT)}")
    return 1 if lines else 0


if __name__ == "__main__":
    sys.exit(main())
