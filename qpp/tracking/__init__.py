"""MLflow tracking for qpp runs: where the store is, the experiment, the run key, and batched logging.

``tracking.uri`` names the store: null means the default store the entry point gives (``pipelines`` gives the
embedded SQLite store ``<project root>/mlflow.db``, an absolute URI, with artifacts in ``mlartifacts/`` beside
it); ``tracking.uri=http://host:port`` points at an MLflow server instead. Every function here takes the URI
explicitly and works through an :class:`mlflow.MlflowClient`: no global MLflow state (``mlflow.set_tracking_uri``,
``set_experiment``, active runs) is used, so runs in one process never leak into each other. Nothing happens
at import: entry points call :func:`configure_environment` (telemetry off, bounded HTTP calls, the default
store), and MLflow itself is imported lazily, so that validating a config or computing a run key stays fast.

A run resolves its destination once, ``t = target(cfg)``, and opens its experiment once per process,
``open_experiment(t)``; then ``client(t.uri)``.

=====================  ======================================================================================
module                 concern
=====================  ======================================================================================
``environment``        `configure_environment`: the one place MLflow's environment defaults are set
``uri``                `resolve_uri` (symlinks followed), `check_server`, `scrub`, `take_credentials` (no password
                       in any text or file)
``store``              `client`, `check_store`: every SQLite file checked once before MLflow opens it
``storefile``          what a file at a store's path is: created whole, refused unless a whole store
``locks``              the creation lock and file identity (resolved path, inode), `retry_busy`
``experiments``        `Target`, `target`, `open_experiment`, `ensure_experiment`, `known_experiment`
``identity``           `run_key`, `flatten_params`, `git_commit`, `find_runs`, `finished_keys`
``log``                `log_params`, `metric_rows`, `series_rows`, `log_rows`
``lease``              run ownership: one job per run key, stale RUNNING runs
``processes``          a run's owner (its tags) and whether it is provably gone
``watch``              a job's threads: heartbeat, the watch on the launching process (a worker never outlives it)
``slurm``              what SLURM says of a run's owner
``schema``             every tag, series, metric and artifact name a run writes
``_mlflow``,           every use of MLflow's internals (behind a client; a store's schema and what sqlite3 reads of
``_mlflow_sqlite``     its file), each with its fallback
``ui``, ``pg_server``  ``make mlflow-ui`` (saved views, descriptions) and the PostgreSQL-backed server
=====================  ======================================================================================
"""

from __future__ import annotations

from qpp.tracking._mlflow import CLIENT_MODULES, read_artifact_uris, read_histories, read_runs, run_status
from qpp.tracking.environment import configure_environment
from qpp.tracking.experiments import (CHECKED_TAG, Target, artifact_location_for, ensure_experiment,
                                      experiment_artifact_location, experiment_name, foreign_artifacts, forget,
                                      known_experiment, open_experiment, target, warn_foreign_artifacts)
from qpp.tracking.identity import (PARAM_MAX_CHARS, RUN_KEY_EXCLUDED, find_runs, finished_keys, flatten_params,
                                   git_commit, mark_stale_running, param_value, run_key)
from qpp.tracking.log import log_metrics, log_params, log_rows, log_series, metric_rows, series_rows
from qpp.tracking.store import SQLITE_TIMEOUT, StoreError, check_store, client, retry_busy, store_message
from qpp.tracking.uri import (DEFAULT_STORE_VAR, TrackingError, check_server, default_store_uri, is_server,
                              resolve_uri, scrub, sqlite_path, take_credentials)

__all__ = [
    "CHECKED_TAG",
    "CLIENT_MODULES",
    "DEFAULT_STORE_VAR",
    "PARAM_MAX_CHARS",
    "RUN_KEY_EXCLUDED",
    "SQLITE_TIMEOUT",
    "StoreError",
    "Target",
    "TrackingError",
    "artifact_location_for",
    "check_server",
    "check_store",
    "client",
    "configure_environment",
    "default_store_uri",
    "ensure_experiment",
    "experiment_artifact_location",
    "experiment_name",
    "find_runs",
    "finished_keys",
    "flatten_params",
    "foreign_artifacts",
    "forget",
    "git_commit",
    "is_server",
    "known_experiment",
    "log_metrics",
    "log_params",
    "log_rows",
    "log_series",
    "mark_stale_running",
    "metric_rows",
    "open_experiment",
    "param_value",
    "read_artifact_uris",
    "read_histories",
    "read_runs",
    "resolve_uri",
    "retry_busy",
    "run_status",
    "run_key",
    "scrub",
    "series_rows",
    "sqlite_path",
    "store_message",
    "take_credentials",
    "target",
    "warn_foreign_artifacts",
]
