"""Parallel speedup: a paper table swept with 2 and 4 joblib workers against 1, side by side in one run.

    python benchmarks/parallel.py [--experiment table2] [--seeds 50] [--workers 2,4] [--repeats 3] [--new-store]

Both sweeps go into one SQLite store, each into an MLflow experiment of its own (so nothing is skipped);
store and experiments are created first, as they exist after a user's first sweep (MLflow's schema
creation is a one-off cost, timed and printed apart). The ratio of the sweeps' wall times is the speedup
(target >= 1.8x for 2 workers on 2 cores). The set of sweeps (1 worker, then each of --workers) is repeated
(these machines are noisy): each set's ratios and the medians are printed, with the machine's load average
before and after. With --new-store each sweep instead creates its own new store, schema and
experiment included. Both sweeps run the same jobs, and their summaries are compared.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", "QPP_PROGRESS": "0"}


def create_store(store: Path, experiments: list[str]) -> float:
    """Create the store's MLflow schema and `experiments` in a process of its own; return the seconds."""
    code = "import sys; from qpp import tracking; [tracking.ensure_experiment(sys.argv[1], e) for e in sys.argv[2:]]"
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code, f"sqlite:///{store}", *experiments], cwd=ROOT, env=ENV,
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def sweep(tmp: Path, store: Path, name: str, experiment: str, seeds: int, workers: int) -> tuple[float, dict]:
    cmd = [sys.executable, "-m", "pipelines.train", "-m", f"experiment={experiment}", f"seed=range(0,{seeds})",
           f"tracking.uri=sqlite:///{store}", f"tracking.experiment=bench-{name}", f"hydra.sweep.dir={tmp / name}",
           "hydra/launcher=joblib", f"hydra.launcher.n_jobs={workers}"]
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, env=ENV, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    summaries = {}
    for f in (tmp / name).glob("*/summary.json"):
        s = json.loads(f.read_text())
        if s.get("status") == "FINISHED":
            summaries[s["run_key"]] = {k: v for k, v in s.items() if k in (
                "episodes_to_convergence", "path_length", "env_steps", "q_updates")}
    return wall, summaries


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", default="table2")
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--workers", default="2,4", help="worker counts compared with 1, comma-separated")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--new-store", action="store_true", help="each sweep creates its own new store")
    args = parser.parse_args()
    counts = [int(w) for w in str(args.workers).split(",") if w.strip()]
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    sets, same, schema, jobs = [], True, None, 0
    for rep in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            names = ["w1", *[f"w{w}" for w in counts]]
            stores = {n: tmp / f"{n}.db" for n in names} if args.new_store else dict.fromkeys(names, tmp / "store.db")
            if not args.new_store:
                schema = create_store(stores["w1"], [f"bench-{n}" for n in names])
            walls, summaries = {}, {}
            for n, w in zip(names, [1, *counts]):
                walls[w], summaries[w] = sweep(tmp, stores[n], n, args.experiment, args.seeds, w)
        sets.append(walls)
        jobs = len(summaries[1])
        same = same and all(s == summaries[1] for s in summaries.values()) and jobs == args.seeds * 2
        print(f"  set {rep + 1}: " + ", ".join(f"{w} worker{'s' if w > 1 else ''} {walls[w]:.1f} s" for w in walls)
              + "; " + ", ".join(f"{w}: {walls[1] / walls[w]:.2f}x" for w in counts), flush=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    where = ("each sweep into a new SQLite store (schema creation included)" if args.new_store else
             f"all into one SQLite store, store and experiments created first ({schema:.1f} s, in none)")
    print(f"{args.experiment}, seeds 0..{args.seeds - 1} ({jobs} jobs), {where}:")
    for w in counts:
        ratios = sorted(walls[1] / walls[w] for walls in sets)
        print(f"  {w} workers vs 1: speedup median {statistics.median(ratios):.2f}x over {len(sets)} sets "
              f"(range {ratios[0]:.2f}-{ratios[-1]:.2f}{'; target >= 1.8x' if w == 2 else ''}); median walls "
              f"{statistics.median(s[1] for s in sets):.1f} s vs {statistics.median(s[w] for s in sets):.1f} s")
    print(f"identical summaries in every sweep: {same}")


if __name__ == "__main__":
    main()
