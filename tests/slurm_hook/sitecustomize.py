"""Test hook of tests/test_slurm.py, on PYTHONPATH of the sweeps it starts (and so of their SLURM jobs).

With QPP_TEST_BLOCK=DIR:SEEDS (seeds comma-separated), a job training one of SEEDS writes
``DIR/waiting-s<seed>-r<SLURM_RESTART_COUNT>`` (JSON: its pid, SLURM_JOB_ID as "id", and as "job" the id that
names this job alone to scancel and scontrol: ``ARRAYID_TASK`` for an array task) once its MLflow run is
RUNNING, and then waits until ``DIR/go`` exists before it trains: a job the test holds mid-run, on a state the
test controls. With QPP_TEST_IGNORE_TERM=1 the held job ignores SIGTERM, so that SLURM ends it with SIGKILL and
its run stays RUNNING, as a node that dies leaves it. Without QPP_TEST_BLOCK nothing changes.
"""

import os

if os.environ.get("QPP_TEST_BLOCK"):
    import json
    import signal
    import time
    from pathlib import Path

    import qpp.learn

    folder, _, seeds = os.environ["QPP_TEST_BLOCK"].rpartition(":")
    held = {int(s) for s in seeds.split(",") if s}
    real = qpp.learn.train

    def train(algo, grid, seed, *args, **kwargs):
        if seed in held and not (Path(folder) / "go").exists():
            if os.environ.get("QPP_TEST_IGNORE_TERM") == "1":
                signal.signal(signal.SIGTERM, signal.SIG_IGN)
            restarts = os.environ.get("SLURM_RESTART_COUNT", "0")
            array = os.environ.get("SLURM_ARRAY_JOB_ID"), os.environ.get("SLURM_ARRAY_TASK_ID")
            who = {"pid": os.getpid(), "id": os.environ.get("SLURM_JOB_ID"), "restarts": restarts,
                   "job": "_".join(array) if all(array) else os.environ.get("SLURM_JOB_ID")}
            tmp = Path(folder) / f".waiting-s{seed}-r{restarts}"
            tmp.write_text(json.dumps(who))
            tmp.rename(Path(folder) / f"waiting-s{seed}-r{restarts}")
            while not (Path(folder) / "go").exists():
                time.sleep(0.2)
        return real(algo, grid, seed, *args, **kwargs)

    qpp.learn.train = train
