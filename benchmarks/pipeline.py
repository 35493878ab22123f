"""Pipeline overhead: the cost of one run through Hydra's config, MLflow on SQLite and the artifacts,
minus its training time, with where it goes (metric logging, figures, the rest), and the store's growth.

    python benchmarks/pipeline.py [--runs 10] [--algorithm q] [--figures none|all] [--series charted|all]
                                  [--compose sweep|full]

Runs `qpp.run.run_job` in one process into a temporary SQLite store (as a sweep's job does),
after one warm-up run. Each job's config is composed as a sweep's launcher composes it (``--compose sweep``:
qpp's sweeper's `CachingConfigLoader` over Hydra's loader, then the hydra node dropped as Hydra's run_job
does), or by Hydra's compose API in full (``--compose full``, what a single run costs); targets: under 0.15 s per run beyond training (median, q on env1), and
under 150 KB of store per run (database growth plus artifacts, measured over the timed runs).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

from hydra import compose, initialize_config_dir  # noqa: E402

from qpp.config import register_configs  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--algorithm", default="q")
    parser.add_argument("--figures", default="none", choices=("none", "all"))
    parser.add_argument("--series", default="charted", choices=("charted", "all"))
    parser.add_argument("--compose", default="sweep", choices=("sweep", "full"))
    args = parser.parse_args()
    from qpp import plots, tracking
    from qpp.run import run_job

    register_configs()
    spent = {"series": 0.0, "png": 0.0}

    def timed(name, fn):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[name] += time.perf_counter() - t0
        return wrapper

    tracking.log_rows = timed("series", tracking.log_rows)
    plots.save_path_png = timed("png", plots.save_path_png)

    with tempfile.TemporaryDirectory() as tmp:
        uri = f"sqlite:///{tmp}/bench.db"
        overheads, trains, series, png, composing = [], [], [], [], []
        common = [f"tracking.uri={uri}", "experiment=table2", f"tracking.figures={args.figures}",
                  f"tracking.series={args.series}", f"algorithm={args.algorithm}"]
        job_config = sweep_composer() if args.compose == "sweep" else None
        for i in range(args.runs + 1):
            with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
                t0 = time.perf_counter()
                if job_config is not None:
                    cfg = job_config([*common, f"seed={i}"])
                else:
                    cfg = compose("config", overrides=[*common, f"seed={i}"])
                composed = time.perf_counter() - t0
                spent.update(series=0.0, png=0.0)
                out = run_job(cfg, output_dir=Path(tmp) / f"job{i}", show_progress=False)
                wall = time.perf_counter() - t0
            if i == 0:
                before = store_size(Path(tmp))
                continue  # warm-up: schema creation, imports, numba cache
            trains.append(out["train_seconds"])
            overheads.append(wall - out["train_seconds"])
            series.append(spent["series"])
            png.append(spent["png"])
            composing.append(composed)
            n_episodes = out["n_episodes"]
        after = store_size(Path(tmp))
    med = statistics.median
    grow = {k: (after[k] - before[k]) / args.runs for k in after}
    print(f"machine: {platform.machine()}, python {platform.python_version()}; {args.runs} runs of "
          f"{args.algorithm} on env1 (~{n_episodes:.0f} episodes each), SQLite store")
    print(f"tracking.figures={args.figures}, tracking.series={args.series}, configs composed: {args.compose}")
    print(f"per run: compose + validate + MLflow + artifacts, beyond training: median {med(overheads):.3f} s "
          f"(target < 0.15 s); training {med(trains):.3f} s")
    print(f"  of which composing the config: {med(composing):.3f} s, metrics (series and summary, one insert): "
          f"{med(series):.3f} s, figures: {med(png):.3f} s, "
          f"rest (validation, MLflow calls, artifacts): {med(overheads) - med(composing) - med(series) - med(png):.3f} s")
    total = grow["db"] + grow["artifacts"]
    print(f"store per run: {total / 1024:.1f} KB (target < 150 KB): database {grow['db'] / 1024:.1f} KB "
          f"({grow['metrics']:.0f} metric rows, {grow['params']:.0f} params, {grow['tags']:.0f} tags), "
          f"artifacts {grow['artifacts'] / 1024:.1f} KB")


def sweep_composer():
    """A function overrides -> the task config a sweep's job gets: composed by qpp's sweeper's CachingConfigLoader
    (as the launcher does), then without the hydra node (as Hydra's run_job hands it to the task)."""
    import copy

    from hydra.types import RunMode
    from omegaconf import open_dict, read_write

    from pipelines.cli import register_configs

    register_configs()
    from hydra_plugins.qpp_sweeper import CachingConfigLoader
    from hydra_plugins.qpp_sweeper._hydra_private import config_loader

    inner = config_loader(str(ROOT / "conf"))
    master = inner.load_configuration("config", overrides=["hydra/launcher=joblib"], run_mode=RunMode.MULTIRUN)
    loader = CachingConfigLoader(inner)

    def job_config(overrides: list[str]):
        cfg = copy.deepcopy(loader.load_sweep_config(master_config=master, sweep_overrides=overrides))
        with read_write(cfg), open_dict(cfg):
            del cfg["hydra"]
        return cfg

    return job_config


def store_size(tmp: Path) -> dict[str, float]:
    """Bytes of the SQLite file and of the artifact files, and rows of the metrics, params and tags tables."""
    import sqlite3

    out = {"db": float((tmp / "bench.db").stat().st_size),
           "artifacts": float(sum(p.stat().st_size for p in (tmp / "mlartifacts").rglob("*") if p.is_file()))}
    con = sqlite3.connect(tmp / "bench.db")
    try:
        for table in ("metrics", "params", "tags"):
            out[table] = float(con.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0])
    finally:
        con.close()
    return out


if __name__ == "__main__":
    main()
