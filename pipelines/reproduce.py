"""The main job: the paper's Tables 1-4 (50 seeds each) into the embedded MLflow store, then the report.

    python -m pipelines.reproduce [--experiments table1 table2 table3 table4] [--jobs N] [--serial]
                                  [-- extra Hydra overrides for every sweep]
    python -m pipelines.reproduce --all      # the committed report's experiments but the longest ones (make study)
    python -m pipelines.reproduce --full     # --all, then the tuning, the scaling studies, transplant and tuned (make study-full)

Each table is one Hydra multirun (``python -m pipelines.train -m experiment=tableN``) on the joblib
launcher with N workers (default: the machine's cores); jobs already FINISHED in the store are skipped,
so an interrupted reproduction resumes where it stopped. The sweeps run one after the other in this process, so
that one pool of workers serves them all (`qpp.sweep.pool`: each worker imports MLflow and loads the kernels once,
not once a sweep); ``--process-per-sweep`` runs each in a process of its own instead. A sweep stopped by a
signal (exit 129, 130, 143) stops the study there. ``--full`` runs the tuning (``python -m pipelines.tune``: it
resumes too, and writes conf/algorithm/tuned_*.yaml) after the study's experiments, then `FULL`'s experiments
(the scaling studies up to 256 x 256, transplant and tuned), which would take ``make study`` far past 30 minutes
on 2 cores. The report stage then rewrites ``reports/``
(``report.out=reports``; it refuses to replace a committed report with one that would lose sections, e.g.
after ``--experiments table1``: ``--force`` replaces it anyway, ``--report-out DIR`` writes elsewhere).
Prints the wall time of every stage and where the report is.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from pipelines import cli as shell

ROOT = shell.checkout_root()
"""The checkout the sweeps run in (its outputs/ and reports/); None for an installed qpp: the current folder."""
TABLES = ["table1", "table2", "table3", "table4"]
STUDY = [*TABLES, "readings", "table4_family", "ablation_ladder", "ablation_loo", "baselines", "movingai",
         "beyond", "beyond_env1", "beyond_random", "generalisation"]
"""The committed report's experiments that `--all` (make study) runs, in this order (those without a config are
skipped); `FULL` holds the rest."""
FULL = ["scaling", "scaling_kinds", "transplant", "tuned"]
"""What `--full` (make study-full) runs after `STUDY` and the tuning: the scaling studies at benchmark size
(docs/benchmarks.md) and the fair-comparison experiments (docs/fair-comparisons.md; tuned evaluates the tuning's
presets)."""


TUNE = "tune"
"""The tuning's stage of `--full` (``python -m pipelines.tune``)."""


def tune_command(jobs: int, overrides: list[str]) -> list[str]:
    """The tuning stage's command: every preset of the tuning, `jobs` workers, the sweeps' store if the overrides
    name one (``tracking.uri=...``)."""
    store = [o.partition("=")[2] for o in overrides if o.startswith("tracking.uri=")]
    return [sys.executable, "-m", "pipelines.tune", "--jobs", str(jobs), *(["--store", store[-1]] if store else [])]


TRAIN = ["-m", "pipelines.train"]
"""How a stage's command names the training entry point (its sweeps run in this process, `sweep_here`)."""
STOPPED = (129, 130, 143)
"""Exit statuses of a sweep stopped by SIGHUP, Ctrl-C or SIGTERM: the study stops there."""


def run(cmd: list[str], here: bool = True) -> int:
    """A stage's command: a sweep of the training entry point in this process (`sweep_here`) when `here`, any other
    command (or with `here` false) in a process of its own, in the checkout's root; its exit status."""
    print("+ " + " ".join(cmd), flush=True)
    if here and cmd[1:3] == TRAIN:
        return sweep_here(cmd[3:])
    from qpp.sweep import pool

    pool.shutdown()  # another program's stage: the workers kept for the sweeps would only wait
    return subprocess.call(cmd, cwd=ROOT)


def sweep_here(argv: list[str]) -> int:
    """``python -m pipelines.train ARGV`` in this process (`pipelines.train.cli`), in the checkout's root, with its
    own command line (sys.argv, and QPP_ARGV for its runs' command.txt); its exit status. The workers of its
    parallel sweep stay for the next one (`qpp.sweep.pool`)."""
    import shlex

    from pipelines import train

    saved = sys.argv, os.environ.get("QPP_ARGV"), os.getcwd()
    sys.argv = [train.__file__, *argv]
    os.environ["QPP_ARGV"] = shlex.join(["python", *TRAIN, *argv])
    try:
        if ROOT is not None:
            os.chdir(ROOT)
        return train.cli()
    finally:
        sys.argv = saved[0]
        if saved[1] is None:
            os.environ.pop("QPP_ARGV", None)
        else:
            os.environ["QPP_ARGV"] = saved[1]
        os.chdir(saved[2])


REFUSAL = "error: not replacing the report"
"""How the report stage's refusal to replace a fuller report begins (exit status 2)."""


def report(out: str, force: bool) -> tuple[int, Path | None]:
    """The report stage into `out`; when it refuses to replace a fuller report there (a fresh clone's store
    lacks the committed report's other sweeps), the report goes to its own outputs/report/<time>/ instead, and
    the refusal is said as a note, not as an ``error:`` line (the reproduction succeeded). The first try's Hydra
    folder is a temporary one, so a refused try leaves no empty folder behind. Returns (exit status, REPORT.md
    written or None)."""
    import tempfile

    cmd = [sys.executable, "-m", "pipelines.report", f"report.out={out}", *(["report.force=true"] if force else [])]
    print("+ " + " ".join(cmd), flush=True)
    with tempfile.TemporaryDirectory(prefix="qpp-report-") as scratch:  # Hydra's .hydra/ and log of this try
        proc = subprocess.run([*cmd, f"hydra.run.dir={scratch}"], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    refusal = [line for line in proc.stderr.splitlines() if line.startswith(REFUSAL)]
    if proc.returncode == 2 and refusal:
        sys.stderr.writelines(line + "\n" for line in proc.stderr.splitlines() if not line.startswith(REFUSAL))
        print(f"{out}/ kept: {kept_reason(refusal[0])}; writing this report to its own folder (--force replaces "
              f"{out}/)", flush=True)
        cmd = cmd[:3]
        print("+ " + " ".join(cmd), flush=True)
        proc = subprocess.run(cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True)
    sys.stderr.write(proc.stderr)
    written = [line.split()[1] for line in proc.stderr.splitlines() if line.startswith("report: ")]
    return proc.returncode, Path(written[-1]) if written and proc.returncode == 0 else None


def kept_reason(line: str) -> str:
    """The report stage's refusal line as the reason a fuller report is kept: what it has that this one would
    not (``it has results that this one would not (Table 2: ...)``)."""
    reason = line.removeprefix("error: ").split(": ", 1)[-1]
    return reason.split("; write elsewhere", 1)[0]


def stage_table(timings: list[tuple[str, float, int]]) -> str:
    """The closing table: each stage's wall time and its share of the total (a failed stage names its exit)."""
    total = sum(t for _, t, _ in timings)
    lines = ["", "wall time per stage:"]
    for name, seconds, code in timings:
        share = 100 * seconds / total if total > 0 else 0.0
        lines.append(f"  {name:15s} {seconds:8.1f} s {share:5.1f} %{'' if code == 0 else f'  (exit {code})'}")
    lines.append(f"  {'total':15s} {total:8.1f} s")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Reproduce the paper's Tables 1-4 and write the report.")
    parser.add_argument("--experiments", nargs="+", default=None, help="experiments to run (default: Tables 1-4)")
    parser.add_argument("--all", action="store_true", help="every experiment of the committed report (STUDY)")
    parser.add_argument("--full", action="store_true", help="--all, then the tuning and FULL (make study-full)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="joblib workers per sweep")
    parser.add_argument("--serial", action="store_true", help="run the sweeps in one process (basic launcher)")
    parser.add_argument("--process-per-sweep", action="store_true",
                        help="run each sweep in a process of its own (its own workers), not in this one")
    parser.add_argument("--no-report", action="store_true")
    parser.add_argument("--report-out", default="reports", help="report folder (default: reports/)")
    parser.add_argument("--force", action="store_true", help="replace the report even if it would lose sections")
    parser.add_argument("overrides", nargs="*", help="Hydra overrides passed to every sweep")
    args = parser.parse_args(argv)

    launcher = [] if args.serial else ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={args.jobs}"]
    timings: list[tuple[str, float, int]] = []
    failed = 0
    written = None
    if (args.all or args.full) and args.experiments:
        parser.error("--all/--full and --experiments exclude each other")
    study = args.all or args.full
    names = [*STUDY, TUNE, *FULL] if args.full else STUDY if study else (args.experiments or TABLES)
    conf = shell.conf_dir()
    names = [n for n in names if n == TUNE or (conf / "experiment" / f"{n}.yaml").is_file() or not study]
    from qpp.sweep import pool

    try:
        for name in names:
            t0 = time.perf_counter()
            if name == TUNE:
                code = run(tune_command(1 if args.serial else args.jobs, args.overrides))
            else:
                code = run([sys.executable, *TRAIN, "-m", f"experiment={name}", *launcher, *args.overrides],
                           here=not args.process_per_sweep)
            timings.append((name, time.perf_counter() - t0, code))
            failed += code != 0
            if code in STOPPED:
                print(stage_table(timings))
                return code
    finally:
        pool.shutdown()
    if not args.no_report:
        t0 = time.perf_counter()
        code, written = report(args.report_out, args.force)
        timings.append(("report", time.perf_counter() - t0, code))
        failed += code != 0
    print(stage_table(timings))
    if not args.no_report and written is not None:
        print(f"report: {written}")
    return 1 if failed else 0


if __name__ == "__main__":
    shell.main_block(lambda: shell.run(main))
