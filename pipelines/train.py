"""Training pipeline: one Hydra-composed config -> one MLflow run; multiruns are sweeps of those.

One run::

    python -m pipelines.train algorithm=sspfq map=env1 seed=3

A paper table (a declared sweep, conf/experiment/), serially or on both cores::

    python -m pipelines.train -m experiment=table2
    python -m pipelines.train -m experiment=table2 hydra/launcher=joblib        # hydra.launcher.n_jobs=N

On a SLURM cluster, with an MLflow server the nodes can reach (SQLite files on shared disks do not take
concurrent writers from many nodes). The server has no authentication: it binds to 127.0.0.1 (this machine
only) as below; for the nodes, give ``--host`` the head node's cluster-internal address instead, never
0.0.0.0 on a machine reachable from outside::

    mlflow server --host 127.0.0.1 --port 5000 --backend-store-uri sqlite:///$PWD/mlflow-server.db \
        --artifacts-destination $PWD/mlartifacts-server
    python -m pipelines.train -m experiment=table2 hydra/launcher=submitit_slurm \
        tracking=server tracking.uri=http://HEAD_NODE:5000 hydra.launcher.partition=PART \
        hydra.launcher.timeout_min=30 hydra.launcher.cpus_per_task=1 hydra.launcher.array_parallelism=50

Re-running any sweep skips the jobs that already have a FINISHED run (``rerun=true`` forces them).

`main` is the thin ``@hydra.main`` task function: one job = one `qpp.run.run_job` (checks, training and the
MLflow run; tests call it directly); `qpp.sweep.SweepCallback` does the once-per-run and once-per-sweep work
(checks, MLflow schema and experiment, numba cache, progress line, summary); `cli` is the command-line entry
(`pipelines.cli.run`: user mistakes are one ``error: ...`` line and exit status 2).

What a run logs (the MLflow schema; the report stage reads exactly this):

* tags ``qpp.preset`` (algorithm.name), ``qpp.map``, ``qpp.experiment`` (experiment config name or
  ``none``), ``qpp.seed``, ``qpp.variant`` (`qpp.variant.variant_id`: the config but the seed, and the maps'
  contents), ``qpp.variant_label`` (`qpp.variant_label.readable_label`: ``q``, ``q[alpha=0.25]``),
  ``qpp.overrides`` (the job's overrides that its experiment does not declare, as typed), ``qpp.git_commit`` (``<sha>[-dirty]`` or ``unknown``), ``qpp.run_key``,
  ``qpp.version``, ``qpp.output_dir``, ``qpp.map_digest`` (the map's contents, `qpp.maps.Grid.digest`),
  ``qpp.source_map`` and ``qpp.source_map_digest`` (transfer only), ``qpp.error`` (FAILED/KILLED
  only), ``qpp.superseded_by`` (on an older FINISHED run after a ``rerun=true``), ``mlflow.runName``
  (``<variant label>-<map>-s<seed>``, e.g. ``q-env1-s0``, ``q[alpha=0.25]-env1-s0``), ``mlflow.note.content`` (the run's description: preset, switches, map, seed,
  outcome; `qpp.run.run_description`), ``mlflow.source.git.commit``, ``mlflow.source.name``, ``mlflow.user``;
* params: the resolved config flattened (`qpp.tracking.flatten_params`), and ``map.<key>`` for the map's
  metadata;
* series (step = episode): ``train/steps`` and ``train/greedy_path_length`` (the ends of its stretches of
  equal values, `qpp.run.run_ends`), or with ``tracking.series=all`` ``train/<f>`` for f in `SERIES`; transfer runs
  also ``source/train/<f>``;
* summary metrics (step 0): `qpp.tracking.schema.SUMMARY_METRICS`: ``episodes_to_convergence`` and ``converged`` of the
  configured ``convergence.criterion``, and ``episodes_to_convergence_<c>`` and ``converged_<c>`` (0/1) for
  c in length, identical, optimal (each episodes_to_convergence* only when converged; path_length and
  path_over_optimal only when the final greedy path reaches the goal); transfer runs also
  ``source/<metric>``;
* artifacts: ``config.yaml``, ``command.txt``, ``episodes.csv.gz`` (every per-episode record), ``q_table.npy``;
  transfer runs also ``source_episodes.csv.gz``; with ``tracking.figures=all`` also ``path.png`` (and
  ``source_path.png``).

The Hydra job folder gets ``summary.json`` (status, run_id, run_key, summary metrics) and ``episodes.csv``.
"""

from __future__ import annotations

import logging
import os
import shlex
from typing import Any

import hydra
from omegaconf import DictConfig

from pipelines import cli as shell


@hydra.main(version_base="1.3", config_path=shell.config_path(), config_name="config")
def main(cfg: DictConfig) -> dict[str, Any]:
    """Hydra task function: one job = one `qpp.run.run_job` (`qpp.sweep.single_job`, or in a multirun
    `qpp.sweep.sweep_job`, where a failing job never stops the sweep)."""
    from qpp import sweep

    if sweep.in_multirun():
        return sweep.sweep_job(cfg)
    with shell.user_errors():
        return sweep.single_job(cfg)


def cli() -> int:
    """``python -m pipelines.train``: Hydra's main, with user mistakes as one line and exit status 2.

    ``-v`` (or ``--verbose``) anywhere on the command line shows Hydra's launcher lines
    (`qpp.sweep.LAUNCHER_LOGGERS`). Exit status: 0 on success (a multirun: every job FINISHED or SKIPPED), 1
    when a multirun job failed (or a single run raised), 2 for a user mistake (bad config, map, override or
    tracking store; an output, sweep or artifact folder that is read-only or full), 130 on Ctrl-C, 143 on
    SIGTERM, 129 on SIGHUP.
    """
    from qpp import sweep
    from qpp.run import command_argv, sigterm_as_interrupt

    shell.take_credentials()
    os.environ.setdefault("QPP_ARGV", shlex.join(command_argv()))
    sweep.quiet_launchers(not shell.take_flags(("-v", "--verbose")))
    logging.raiseExceptions = False  # a log file on a full disk: no "--- Logging error ---" tracebacks
    sweep.SWEEP.reset()
    shell.register_configs()
    with sigterm_as_interrupt():  # SIGTERM and SIGHUP stop a sweep as Ctrl-C does: its runs end KILLED
        return shell.run(main, hydra_message=shell.hydra_message, interrupted=sweep.interrupted,
                         os_error=sweep.folder_error, status=sweep.exit_status, cleanup=sweep.SWEEP.stop)


def _program() -> int:
    """`cli` as the program (``python -m pipelines.train``): then this process's workers (`qpp.sweep.pool`), idle
    now or still importing (a sweep whose every job was skipped before launch sent them none), are ended rather than
    waited for (~10 s of imports on 2 cores). `pipelines.reproduce` calls `cli` itself and keeps them for its
    next sweep."""
    from qpp.sweep import pool

    try:
        return cli()
    finally:
        pool.shutdown(kill=True)


if __name__ == "__main__":
    # Re-import under the package name, so that the task function and the callback that joblib and
    # submitit pickle are `pipelines.train.*` (importable in the workers), not `__main__.*`.
    from pipelines.train import _program

    shell.main_block(_program)
