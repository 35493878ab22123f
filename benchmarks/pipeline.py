"""Pipeline overhead: the cost of one run through Hydra's config, MLflow on SQLite and the artifacts,
minus its training time, with where it goes (series logging, path PNG, the rest).

    python benchmarks/pipeline.py [--runs 10] [--algorithm q]

Runs `pipelines.train.run_job` in one process into a temporary SQLite store (as a sweep's job does),
after one warm-up run; target: under 0.3 s per run beyond training, so that a 400-run reproduction is
dominated by learning.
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
    args = parser.parse_args()
    import pipelines.train as pt
    from qpp import plots, tracking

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

    tracking.log_series = timed("series", tracking.log_series)
    plots.save_path_png = timed("png", plots.save_path_png)

    with tempfile.TemporaryDirectory() as tmp:
        uri = f"sqlite:///{tmp}/bench.db"
        overheads, trains, series, png = [], [], [], []
        for i in range(args.runs + 1):
            with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
                t0 = time.perf_counter()
                cfg = compose("config", overrides=[f"algorithm={args.algorithm}", f"seed={i}",
                                                   f"tracking.uri={uri}", "experiment=table2"])
                spent.update(series=0.0, png=0.0)
                out = pt.run_job(cfg, output_dir=Path(tmp) / f"job{i}", show_progress=False)
                wall = time.perf_counter() - t0
            if i == 0:
                continue  # warm-up: schema creation, imports, numba cache
            trains.append(out["train_seconds"])
            overheads.append(wall - out["train_seconds"])
            series.append(spent["series"])
            png.append(spent["png"])
            n_episodes = out["n_episodes"]
    med = statistics.median
    print(f"machine: {platform.machine()}, python {platform.python_version()}; {args.runs} runs of "
          f"{args.algorithm} on env1 (~{n_episodes:.0f} episodes each), SQLite store")
    print(f"per run: compose + validate + MLflow + artifacts, beyond training: median {med(overheads):.3f} s "
          f"(target < 0.3 s); training {med(trains):.3f} s")
    print(f"  of which per-episode series (log_batch): {med(series):.3f} s, path PNG: {med(png):.3f} s, "
          f"rest: {med(overheads) - med(series) - med(png):.3f} s")


if __name__ == "__main__":
    main()
