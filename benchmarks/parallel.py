"""Parallel speedup: a paper table swept with 2 joblib workers against 1, side by side in one run.

    python benchmarks/parallel.py [--experiment table2] [--seeds 50] [--workers 2]

Each sweep goes into its own new SQLite store (so nothing is skipped); the ratio of wall times is the
speedup (target >= 1.6x on 2 cores). Both sweeps run the same jobs, and their summaries are compared.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def sweep(tmp: Path, name: str, experiment: str, seeds: int, workers: int) -> tuple[float, dict]:
    store = tmp / f"{name}.db"
    cmd = [sys.executable, "-m", "pipelines.train", "-m", f"experiment={experiment}", f"seed=range(0,{seeds})",
           f"tracking.uri=sqlite:///{store}", f"hydra.sweep.dir={tmp / name}",
           "hydra/launcher=joblib", f"hydra.launcher.n_jobs={workers}"]
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", "QPP_PROGRESS": "0"}
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    summaries = {}
    for f in (tmp / name).glob("*/summary.json"):
        s = json.loads(f.read_text())
        summaries[s["run_key"]] = {k: v for k, v in s.items() if k in ("episodes_to_convergence", "path_length",
                                                                       "env_steps", "q_updates")}
    return wall, summaries


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", default="table2")
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        one, s1 = sweep(Path(tmp), "one", args.experiment, args.seeds, 1)
        many, s2 = sweep(Path(tmp), "many", args.experiment, args.seeds, args.workers)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    print(f"{args.experiment}, seeds 0..{args.seeds - 1} ({len(s1)} jobs): 1 worker {one:.1f} s, "
          f"{args.workers} workers {many:.1f} s; speedup {one / many:.2f}x (target >= 1.6x on 2 cores)")
    print(f"identical summaries: {s1 == s2} ({len(s1)} vs {len(s2)} jobs)")


if __name__ == "__main__":
    main()
