"""Report time on a large store: build a store of synthetic runs of Tables 1-4 through the real logging path,
then time ``python -m pipelines.report`` on it.

    python benchmarks/report.py [--runs 5000] [--store DIR] [--workers 2] [--real N] [--against CHECKOUT]

Each synthetic run goes through the run's own body (`qpp.run.train_and_log`: params, config, the metric series
and summary in one insert, episodes.csv.gz, q_table.npy) with `qpp.learn.train` replaced by a stand-in: the
real result of seed 0 of the same preset and map (trained once per worker), its episode count and steps
jittered by the run's seed. So the store holds what real runs log, row for row, without hours of training.
The store is kept in DIR (default: a folder under the system's temporary folder) and reused when it already
holds the runs; target: the report in under 30 s for 5,000 runs. ``--against CHECKOUT`` times the report of
another checkout of qpp (e.g. an older commit: ``git worktree add /tmp/old COMMIT``) on the same store, the two
alternating `--repeat` times, and prints the ratio of the medians.

On a loaded machine the real path logs ~1 run a second; ``--real N`` logs only N runs that way (or uses the N
FINISHED runs DIR already holds) and makes up the rest by copying those runs' rows in the database (`replicate`:
each copy a new run id and seed, its metric rows, params, tags and artifact folder shared with its original).
"""

from __future__ import annotations

import argparse
import dataclasses
import multiprocessing
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

TABLES = {"table1": ("q", "q_pathnum"), "table2": ("q", "sspfq"), "table3": ("sspfq", "dyna_sspfq"),
          "table4": ("q", "dyna_q")}
"""The synthetic store's experiments and presets (as the paper's Tables 1-4)."""


def jobs(n_runs: int) -> list[tuple[str, str, int]]:
    """(experiment, preset, seed) of `n_runs` runs spread evenly over TABLES' eight experiment-preset pairs."""
    pairs = [(e, p) for e, presets in TABLES.items() for p in presets]
    return [(*pairs[i % len(pairs)], i // len(pairs)) for i in range(n_runs)]


def _jitter(result, seed: int):
    """`result` with its episodes cut or repeated to a seed-dependent count and its steps scaled by noise."""
    import numpy as np

    rng = np.random.default_rng(seed)
    n0 = result.n_episodes
    n = max(2, int(round(n0 * rng.uniform(0.6, 1.4))))
    idx = np.minimum(np.arange(n), n0 - 1) if n > n0 else np.arange(n)
    episodes = {k: v[idx].copy() for k, v in result.episodes.items()}
    episodes["episode"] = np.arange(1, n + 1, dtype=episodes["episode"].dtype)
    floor = result.optimal_length
    noisy = np.maximum(floor, np.round(episodes["steps"] * rng.lognormal(0.0, 0.2, n)))
    episodes["steps"] = noisy.astype(episodes["steps"].dtype)
    e_star = n if result.episodes_to_convergence is not None else None
    return dataclasses.replace(result, episodes=episodes, n_episodes=n, episodes_to_convergence=e_star,
                               env_steps=int(noisy.sum()), train_seconds=float(rng.uniform(0.001, 0.2)))


def build(uri: str, todo: list[tuple[str, str, int]]) -> None:
    """Log the runs `todo` into `uri`, each as `qpp.run.train_and_log` logs a run (training stood in for)."""
    from hydra import compose, initialize_config_dir

    import qpp.learn
    from qpp import tracking
    from qpp.config import register_configs
    from qpp.run import TrackedRun, prepare, train_and_log

    real_train = qpp.learn.train
    real: dict[tuple, object] = {}
    current = {"seed": 0}

    def stand_in(algorithm, grid, seed, train_cfg, convergence_cfg, init_q=None, progress=None):
        key = (str(algorithm.name), grid.name, init_q is not None)
        if key not in real:
            real[key] = real_train(algorithm, grid, 0, train_cfg, convergence_cfg, init_q=init_q)
        return _jitter(real[key], current["seed"] * 7919 + len(grid.name))

    qpp.learn.train = stand_in
    register_configs()
    composed = {}
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        for experiment, preset in {(e, p) for e, p, _ in todo}:
            composed[experiment, preset] = compose("config", overrides=[
                f"experiment={experiment}", f"algorithm={preset}", f"tracking.uri={uri}"])
    c = tracking.client(uri)
    for experiment, preset, seed in todo:
        cfg = composed[experiment, preset].copy()
        cfg.seed = seed
        current["seed"] = seed
        plan = prepare(cfg)
        experiment_id = tracking.ensure_experiment(uri, plan.experiment)
        run = c.create_run(experiment_id, run_name=plan.run_name, tags=plan.tags)
        train_and_log(TrackedRun(c, run.info.run_id, run.info.artifact_uri, None, {}), cfg, plan, [f"seed={seed}"])
        c.set_terminated(run.info.run_id, "FINISHED")


def replicate(db: Path, total: int) -> None:
    """Copy the store's FINISHED runs (rows of runs, params, tags, metrics, latest_metrics) until it holds `total`;
    copy k of a run gets a new run id and seed = its seed + k * (the largest seed + 1), in params and tags."""
    import sqlite3
    import uuid

    con = sqlite3.connect(db)
    try:
        base = [r[0] for r in con.execute("SELECT run_uuid FROM runs WHERE status = 'FINISHED' ORDER BY run_uuid")]
        stride = 1 + max(int(v) for (v,) in con.execute("SELECT value FROM tags WHERE key = 'qpp.seed'"))
        need, k = total - len(base), 0
        while need > 0:
            k += 1
            for old in base[:need]:
                new = uuid.uuid4().hex
                con.execute("INSERT INTO runs SELECT ?, name, source_type, source_name, entry_point_name, user_id, "
                            "status, start_time, end_time, source_version, lifecycle_stage, artifact_uri, "
                            "experiment_id, deleted_time FROM runs WHERE run_uuid = ?", (new, old))
                for table, cols in (("metrics", "key, value, timestamp, step, is_nan"),
                                    ("latest_metrics", "key, value, timestamp, step, is_nan"),
                                    ("params", "key, value"), ("tags", "key, value")):
                    con.execute(f"INSERT INTO {table} (run_uuid, {cols}) SELECT ?, {cols} FROM {table} "
                                "WHERE run_uuid = ?", (new, old))
                for table, key in (("params", "seed"), ("tags", "qpp.seed")):
                    con.execute(f"UPDATE {table} SET value = CAST(CAST(value AS INTEGER) + ? AS TEXT) "
                                "WHERE run_uuid = ? AND key = ?", (k * stride, new, key))
                con.execute("UPDATE tags SET value = ? WHERE run_uuid = ? AND key = 'qpp.run_key'",
                            (uuid.uuid4().hex + uuid.uuid4().hex, new))
            need -= len(base[:need])
        con.commit()
    finally:
        con.close()


def _count(db: Path) -> int:
    import sqlite3

    if not db.is_file():
        return 0
    con = sqlite3.connect(db)
    try:
        return int(con.execute("SELECT COUNT(*) FROM runs WHERE status = 'FINISHED'").fetchone()[0])
    except sqlite3.Error:
        return 0
    finally:
        con.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5000)
    parser.add_argument("--store", type=Path, default=Path(tempfile.gettempdir()) / "qpp-report-bench")
    parser.add_argument("--workers", type=int, default=2, help="processes building the store")
    parser.add_argument("--real", type=int, default=None, help="runs logged through the real path (default: all)")
    parser.add_argument("--against", type=Path, default=None, help="another checkout whose report is timed beside")
    parser.add_argument("--repeat", type=int, default=1, help="timings of each report (alternating with --against)")
    args = parser.parse_args()
    db = args.store.absolute() / "mlflow.db"
    uri = f"sqlite:///{db}"
    real = args.runs if args.real is None else min(args.real, args.runs)
    built = _count(db)
    if built != args.runs:
        if built and args.real is None:
            raise SystemExit(f"error: {db} holds {built} runs, not {args.runs}; remove {args.store} or pick --store")
        if not built:
            from qpp import tracking

            for experiment in TABLES:  # schema and experiments once, before the workers
                tracking.ensure_experiment(uri, experiment)
            t0 = time.perf_counter()
            todo = jobs(real)
            with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
                pool.starmap(build, [(uri, todo[w::args.workers]) for w in range(args.workers)])
            print(f"logged {real} runs through the real path in {time.perf_counter() - t0:.0f} s "
                  f"({args.workers} processes)", flush=True)
        real = _count(db)
        replicate(db, args.runs)
        print(f"{real} runs logged through the real path, copied up to {_count(db)}", flush=True)
    size = db.stat().st_size + sum(p.stat().st_size for p in (db.parent / "mlartifacts").rglob("*") if p.is_file())
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    print(f"store: {_count(db)} FINISHED runs of {', '.join(TABLES)}, {size / 2**20:.0f} MB "
          f"({size / _count(db) / 1024:.0f} KB a run) at {db}")
    walls: dict[str, list[float]] = {"this checkout": [], "against": []}
    for _ in range(max(1, args.repeat)):
        walls["this checkout"].append(_time_report(ROOT, uri, args.store.absolute() / "report"))
        if args.against is not None:
            walls["against"].append(_time_report(args.against.absolute(), uri, args.store.absolute() / "report-against"))
    mine = statistics.median(walls["this checkout"])
    print(f"report: {mine:.1f} s wall, median of {len(walls['this checkout'])} (target < 30 s for 5,000 runs)")
    if args.against is not None:
        theirs = statistics.median(walls["against"])
        print(f"report of {args.against}: {theirs:.1f} s wall, median of {len(walls['against'])}; this checkout / "
              f"that one: {mine / theirs:.2f}x")


def _time_report(checkout: Path, uri: str, out: Path) -> float:
    """Wall seconds of ``python -m pipelines.report`` run in `checkout` (its own qpp and conf/) into `out`."""
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", "PYTHONPATH": str(checkout)}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pipelines.report", f"tracking.uri={uri}", f"report.out={out}",
                           "report.force=true"], cwd=checkout, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"error: the report of {checkout} failed: {proc.stderr[-2000:]}")
    return wall


if __name__ == "__main__":
    main()
