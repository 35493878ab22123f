"""The cost of a run's pictures (path.png, q_values.png): runs with and without them side by side, in one process.

    python benchmarks/pictures.py [--pairs 10] [--algorithm q] [--seeds 50]

Alternates `qpp.run.run_job` with ``tracking.figures=all`` and ``tracking.figures=none`` (configs composed as a
sweep's job gets them, `benchmarks/pipeline.py`'s composer), after one warm-up run of each, into one temporary
SQLite store. Prints the median wall time per run of each and their ratio, the artifact bytes per run of each,
and what the default (``tracking.figures=first``: pictures for the lowest seed of each variant and map) adds to
a sweep of ``--seeds`` seeds a variant: one picture run in that many.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pipeline import sweep_composer  # noqa: E402


def _artifact_bytes(root: Path, run_id: str) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file() and run_id in p.parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=10)
    parser.add_argument("--algorithm", default="q")
    parser.add_argument("--seeds", type=int, default=50, help="seeds a variant in the sweep the default serves")
    args = parser.parse_args()
    from qpp.run import run_job

    job_config = sweep_composer()
    walls: dict[str, list[float]] = {"all": [], "none": []}
    sizes: dict[str, list[int]] = {"all": [], "none": []}
    with tempfile.TemporaryDirectory() as tmp:
        uri = f"sqlite:///{tmp}/bench.db"
        for i in range(args.pairs + 1):
            for figures in ("all", "none") if i % 2 == 0 else ("none", "all"):
                cfg = job_config([f"tracking.uri={uri}", "experiment=table2", f"algorithm={args.algorithm}",
                                  f"tracking.figures={figures}", f"seed={2 * i + (figures == 'all')}"])
                t0 = time.perf_counter()
                out = run_job(cfg, output_dir=Path(tmp) / f"job{i}-{figures}", show_progress=False)
                wall = time.perf_counter() - t0
                if i > 0:  # the first pair warms imports, the store's schema and the kernels
                    walls[figures].append(wall)
                    sizes[figures].append(_artifact_bytes(Path(tmp) / "mlartifacts", out["run_id"]))
    med = statistics.median
    a, n = med(walls["all"]), med(walls["none"])
    sa, sn = med(sizes["all"]), med(sizes["none"])
    print(f"machine: {platform.machine()}, python {platform.python_version()}; {args.pairs} pairs of "
          f"{args.algorithm} runs on env1, alternating, one process, SQLite store")
    print(f"per run, median wall: with pictures {a:.3f} s, without {n:.3f} s: ratio {a / n:.2f}, "
          f"pictures {a - n:.3f} s")
    print(f"artifacts per run: with pictures {sa / 1024:.1f} KB, without {sn / 1024:.1f} KB "
          f"(pictures {(sa - sn) / 1024:.1f} KB)")
    print(f"the default (first seed of each variant and map) on a sweep of {args.seeds} seeds a variant: "
          f"+{(a - n) / args.seeds / n * 100:.1f} % time and +{(sa - sn) / args.seeds / 1024:.1f} KB per run")


if __name__ == "__main__":
    main()
