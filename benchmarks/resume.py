"""A resumed sweep whose jobs have all FINISHED: skipped before launch (`qpp.sweep.prefilter`) against every job
launched to find its run itself (``QPP_SKIP_BEFORE_LAUNCH=0``, the code before), side by side in one run.

    python benchmarks/resume.py [--experiment table2] [--seeds 50] [--workers 2] [--repeats 3]

The experiment's sweep runs once into a new store; then the same sweep again, alternately with and without the
check before launch, `--repeats` times each. Prints each wall time, the medians and their ratio, and checks that
every re-run skipped every job (its closing line).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", "QPP_PROGRESS": "0"}


def sweep(tmp: Path, args: argparse.Namespace, name: str, before_launch: bool) -> tuple[float, str]:
    """One sweep of the experiment into the benchmark's store: (wall seconds, its closing line)."""
    cmd = [sys.executable, "-m", "pipelines.train", "-m", f"experiment={args.experiment}",
           f"seed=range(0,{args.seeds})", f"tracking.uri=sqlite:///{tmp / 'mlflow.db'}",
           f"hydra.sweep.dir={tmp / name}", "hydra/launcher=joblib", f"hydra.launcher.n_jobs={args.workers}"]
    env = {**ENV, "QPP_SKIP_BEFORE_LAUNCH": "1" if before_launch else "0"}
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    done = [line for line in proc.stderr.splitlines() if line.startswith("qpp sweep done")]
    return wall, done[-1] if done else "(no closing line)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", default="table2")
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}; "
          f"load {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory(prefix="qpp-resume-") as name:
        tmp = Path(name)
        wall, line = sweep(tmp, args, "first", True)
        print(f"first sweep: {wall:.1f} s; {line}")
        jobs = int(re.search(r"(\d+) jobs", line).group(1))
        times: dict[bool, list[float]] = {True: [], False: []}
        for i in range(args.repeats):
            for before in (True, False):
                wall, line = sweep(tmp, args, f"again-{i}-{int(before)}", before)
                if f"0 run, {jobs} skipped" not in line:
                    raise SystemExit(f"a re-run did not skip every job: {line}")
                times[before].append(wall)
                print(f"re-run {i + 1}, {'checked before launch' if before else 'every job launched'}: {wall:.1f} s")
    new, old = statistics.median(times[True]), statistics.median(times[False])
    print(f"{jobs} finished jobs re-run on {args.workers} workers: every job launched {old:.1f} s, checked before "
          f"launch {new:.1f} s (medians of {args.repeats}): {old / new:.1f}x; "
          f"{(old - new) / jobs * 1000:.0f} ms saved a job")


if __name__ == "__main__":
    main()
