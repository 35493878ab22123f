"""Parallel speedup: a paper table swept with 2 joblib workers against 1, side by side in one run.

    python benchmarks/parallel.py [--experiment table2] [--seeds 50] [--workers 2] [--repeats 3] [--new-store]

Both sweeps go into one SQLite store, each into an MLflow experiment of its own (so nothing is skipped);
store and experiments are created first, as they exist after a user's first sweep (MLflow's schema
creation is a one-off cost, timed and printed apart). The ratio of the sweeps' wall times is the speedup
(target >= 1.6x on 2 cores). The pair of sweeps is repeated (these machines are noisy): each pair's ratio
and the median are printed. With --new-store each sweep instead creates its own new store, schema and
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
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--new-store", action="store_true", help="each sweep creates its own new store")
    args = parser.parse_args()
    pairs, same, schema = [], True, None
    for rep in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            stores = {"one": tmp / "one.db", "many": tmp / "many.db"} if args.new_store else dict.fromkeys(
                ("one", "many"), tmp / "store.db")
            if not args.new_store:
                schema = create_store(stores["one"], ["bench-one", "bench-many"])
            one, s1 = sweep(tmp, stores["one"], "one", args.experiment, args.seeds, 1)
            many, s2 = sweep(tmp, stores["many"], "many", args.experiment, args.seeds, args.workers)
        pairs.append((one, many))
        same = same and s1 == s2 and len(s1) == args.seeds * 2
        print(f"  pair {rep + 1}: 1 worker {one:.1f} s, {args.workers} workers {many:.1f} s: {one / many:.2f}x",
              flush=True)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    where = ("each sweep into a new SQLite store (schema creation included)" if args.new_store else
             f"both into one SQLite store, store and experiments created first ({schema:.1f} s, in neither)")
    ratios = sorted(one / many for one, many in pairs)
    print(f"{args.experiment}, seeds 0..{args.seeds - 1} ({len(s1)} jobs), {where}:")
    print(f"  speedup median {statistics.median(ratios):.2f}x over {len(pairs)} pairs "
          f"(range {ratios[0]:.2f}-{ratios[-1]:.2f}; target >= 1.6x on 2 cores); median walls "
          f"{statistics.median(p[0] for p in pairs):.1f} s vs {statistics.median(p[1] for p in pairs):.1f} s")
    print(f"identical summaries in every pair: {same}")


if __name__ == "__main__":
    main()
