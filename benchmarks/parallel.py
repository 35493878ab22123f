"""Parallel speedup: a paper table swept with 2 and 4 joblib workers against 1, and qpp's joblib launcher against
Hydra's own, side by side in one run.

    python benchmarks/parallel.py [--experiment table2] [--seeds 50] [--workers 2,4] [--repeats 3] [--new-store]
                                  [--study table1,table2] [--study-seeds 10]

Both sweeps go into one SQLite store, each into an MLflow experiment of its own (so nothing is skipped);
store and experiments are created first, as they exist after a user's first sweep (MLflow's schema
creation is a one-off cost, timed and printed apart). The ratio of the sweeps' wall times is the speedup
(target >= 1.8x for 2 workers on 2 cores). Each parallel sweep runs twice: on qpp's launcher
(``hydra/launcher=joblib``: a pool warmed while the sweep is checked, shared state sent once a worker) and on
Hydra's own joblib launch (``hydra.launcher.backend=loky``, the default backend named, which hands the sweep to
it), so the old and the new launcher are compared on the same jobs. The set of sweeps (1 worker, then each of
--workers on both launchers) is repeated (these machines are noisy): each set's ratios and the medians are
printed, with the machine's load average before and after. With --new-store each sweep instead creates its own
new store, schema and experiment included. Every sweep runs the same jobs, and their summaries are compared.

With --study, the experiments named there also run as one study (``pipelines.reproduce --no-report``, 2
workers) twice, each into a new store: in one process on one pool of workers (new), and with a process per
sweep on Hydra's joblib launch (``--process-per-sweep``, old); their wall times are printed side by side.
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


HYDRAS = ("hydra.launcher.backend=loky",)
"""Overrides that hand a sweep to Hydra's own joblib launch (a joblib key set, to joblib's default backend)."""


def sweep(tmp: Path, store: Path, name: str, experiment: str, seeds: int, workers: int,
          extra: tuple[str, ...] = ()) -> tuple[float, dict]:
    cmd = [sys.executable, "-m", "pipelines.train", "-m", f"experiment={experiment}", f"seed=range(0,{seeds})",
           f"tracking.uri=sqlite:///{store}", f"tracking.experiment=bench-{name}", f"hydra.sweep.dir={tmp / name}",
           "hydra/launcher=joblib", f"hydra.launcher.n_jobs={workers}", *extra]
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


def study(tmp: Path, experiments: list[str], seeds: int, old: bool) -> float:
    """Seconds of ``pipelines.reproduce --no-report --jobs 2`` over `experiments` into a new store: in one process
    on one pool (new), or with `old` a process per sweep on Hydra's joblib launch."""
    name = "old" if old else "new"
    cmd = [sys.executable, "-m", "pipelines.reproduce", "--experiments", *experiments, "--jobs", "2", "--no-report",
           *(["--process-per-sweep", *HYDRAS] if old else []), f"seed=range(0,{seeds})",
           f"tracking.uri=sqlite:///{tmp / f'study-{name}.db'}",
           f"hydra.sweep.dir={tmp / f'study-{name}'}/${{experiment.name}}"]
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, env=ENV, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", default="table2")
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--workers", default="2,4", help="worker counts compared with 1, comma-separated")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--new-store", action="store_true", help="each sweep creates its own new store")
    parser.add_argument("--study", default="", help="experiments run as one study, new against old, comma-separated")
    parser.add_argument("--study-seeds", type=int, default=10, help="seeds of each sweep of --study")
    args = parser.parse_args()
    counts = [int(w) for w in str(args.workers).split(",") if w.strip()]
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    sets, same, schema, jobs = [], True, None, 0
    studies: list[tuple[float, float]] = []
    for rep in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            runs = [("w1", 1, ()), *[(f"w{w}{tag}", w, extra) for w in counts
                                     for tag, extra in (("", ()), ("-hydra", HYDRAS))]]
            stores = ({n: tmp / f"{n}.db" for n, _, _ in runs} if args.new_store else
                      dict.fromkeys([n for n, _, _ in runs], tmp / "store.db"))
            if not args.new_store:
                schema = create_store(stores["w1"], [f"bench-{n}" for n, _, _ in runs])
            walls, summaries = {}, {}
            for n, w, extra in runs:
                walls[n], summaries[n] = sweep(tmp, stores[n], n, args.experiment, args.seeds, w, extra)
            if args.study:
                studies.append((study(tmp, args.study.split(","), args.study_seeds, old=True),
                                study(tmp, args.study.split(","), args.study_seeds, old=False)))
        sets.append(walls)
        jobs = len(summaries["w1"])
        same = same and all(s == summaries["w1"] for s in summaries.values()) and jobs == args.seeds * 2
        print(f"  set {rep + 1}: 1 worker {walls['w1']:.1f} s, " + ", ".join(
            f"{w} workers {walls[f'w{w}']:.1f} s (Hydra's joblib {walls[f'w{w}-hydra']:.1f} s)" for w in counts)
              + "; speedup " + ", ".join(f"{w}: {walls['w1'] / walls[f'w{w}']:.2f}x (Hydra's joblib "
                                         f"{walls['w1'] / walls[f'w{w}-hydra']:.2f}x)" for w in counts)
              + (f"; study old {studies[-1][0]:.1f} s, new {studies[-1][1]:.1f} s" if args.study else ""), flush=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    where = ("each sweep into a new SQLite store (schema creation included)" if args.new_store else
             f"all into one SQLite store, store and experiments created first ({schema:.1f} s, in none)")
    print(f"{args.experiment}, seeds 0..{args.seeds - 1} ({jobs} jobs), {where}:")
    for w in counts:
        for tag, what in (("", "qpp's launcher"), ("-hydra", "Hydra's joblib")):
            ratios = sorted(walls["w1"] / walls[f"w{w}{tag}"] for walls in sets)
            print(f"  {w} workers vs 1, {what}: speedup median {statistics.median(ratios):.2f}x over {len(sets)} "
                  f"sets (range {ratios[0]:.2f}-{ratios[-1]:.2f}{'; target >= 1.8x' if w == 2 else ''}); median "
                  f"walls {statistics.median(s['w1'] for s in sets):.1f} s vs "
                  f"{statistics.median(s[f'w{w}{tag}'] for s in sets):.1f} s")
        gains = sorted(walls[f"w{w}-hydra"] / walls[f"w{w}"] for walls in sets)
        print(f"  {w} workers, Hydra's joblib wall / qpp's: median {statistics.median(gains):.2f}x "
              f"(range {gains[0]:.2f}-{gains[-1]:.2f})")
    if studies:
        gains = sorted(old / new for old, new in studies)
        print(f"study {args.study} (seeds 0..{args.study_seeds - 1}, 2 workers, new stores): old (a process per "
              f"sweep, Hydra's joblib) median {statistics.median(o for o, _ in studies):.1f} s, new (one process, one "
              f"pool) {statistics.median(n for _, n in studies):.1f} s; old / new median "
              f"{statistics.median(gains):.2f}x (range {gains[0]:.2f}-{gains[-1]:.2f})")
    print(f"identical summaries in every sweep: {same}")


if __name__ == "__main__":
    main()
