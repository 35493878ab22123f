"""What a run writes to MLflow and the report reads back: every tag, param, series, metric and artifact name.

Runs are written by `qpp.run` (tags, params, series, summary metrics, artifacts) and read by `qpp.report.load`
and `qpp.tracking.ui`; all import these names from here, so a rename is one edit. The full description of a
run's record is in ``pipelines/train.py``'s docstring.
"""

from __future__ import annotations

# --- tags (every run) -------------------------------------------------------------------------------------
PRESET = "qpp.preset"
"""algorithm.name: the preset of conf/algorithm/."""
MAP = "qpp.map"
EXPERIMENT = "qpp.experiment"
"""The experiment config's name, or ``none``."""
SEED = "qpp.seed"
INFORMATION = "qpp.information"
"""`qpp.switches.information_class`: what the method is told beyond rewards and its own transitions (none, geometry,
oracle)."""
VARIANT = "qpp.variant"
"""`qpp.variant.variant_id`: the config but the seed, and the maps' contents."""
VARIANT_LABEL = "qpp.variant_label"
"""`qpp.variant_label.readable_label`: the variant as a person reads it (``q``, ``q[alpha=0.25]``)."""
OVERRIDES = "qpp.overrides"
"""The job's overrides that its experiment does not declare, as typed."""
GIT_COMMIT = "qpp.git_commit"
RUN_KEY = "qpp.run_key"
VERSION = "qpp.version"
OUTPUT_DIR = "qpp.output_dir"
SOURCE_MAP = "qpp.source_map"
"""Transfer runs only: the source map's name."""
MAP_DIGEST = "qpp.map_digest"
"""`qpp.maps.Grid.digest` of the run's map: its contents (cells, start, goal, moves), as the run key holds them."""
SOURCE_MAP_DIGEST = "qpp.source_map_digest"
"""Transfer runs only: `qpp.maps.Grid.digest` of the source map."""
MAP_FAMILY = "qpp.map_family"
INFORMATION = "qpp.information"
"""The information class of what a run's variant uses (docs/readings.md §9), when the run carries it."""
BLOCKS_ROUTE = "qpp.map.perturb.blocks_route"
ERROR = "qpp.error"
"""FAILED and KILLED runs only."""
LEASE_HOST, LEASE_PID, LEASE_STARTED, LEASE_HEARTBEAT = (
    "qpp.lease.host", "qpp.lease.pid", "qpp.lease.started", "qpp.lease.heartbeat")
"""The owner of a run (`qpp.tracking.lease`): host name, process id, process start time, last heartbeat (unix
seconds)."""
LEASE_SLURM_JOB, LEASE_SLURM_RESTARTS, LEASE_SLURM_CLUSTER = (
    "qpp.lease.slurm_job", "qpp.lease.slurm_restarts", "qpp.lease.slurm_cluster")
"""The SLURM job a run was started in (`qpp.tracking.slurm`): SLURM_JOB_ID, SLURM_RESTART_COUNT, SLURM_CLUSTER_NAME."""
SUPERSEDED_BY = "qpp.superseded_by"
"""On an older FINISHED run after a ``rerun=true``."""
NOTE = "mlflow.note.content"
"""The run's (and an experiment's) description in the MLflow UI."""
RUN_NAME = "mlflow.runName"
SOURCE_NAME = "mlflow.source.name"
SOURCE_TYPE = "mlflow.source.type"
SOURCE_COMMIT = "mlflow.source.git.commit"
USER = "mlflow.user"

# --- experiment tags ------------------------------------------------------------------------------------
CHECKED_WITH_MLFLOW = "qpp.checked_with_mlflow"
"""The MLflow version whose store (schema verified) last opened the experiment (`qpp.tracking.experiments`)."""
AUTO_DESCRIPTION = "qpp.auto_description"
"""The description ``make mlflow-ui`` last wrote (`qpp.tracking.ui`); a note that differs was edited by a user."""

# --- series (step = episode) and summary metrics (step 0) -------------------------------------------------
TRAIN_PREFIX = "train/"
SOURCE_PREFIX = "source/"
"""Transfer runs: the source phase's summary metrics (``source/<m>``) and series (``source/train/<f>``)."""

SERIES = (
    "steps", "return", "epsilon", "learning_rate", "q_updates", "planning_updates", "greedy_path_length",
    "share_set_size", "share_set_length", "subtargets",
)
"""Per-episode records logged as ``train/<name>`` series with ``tracking.series=all`` (step = episode; NaN
entries skipped; a series that is zero in every episode, because its piece is switched off, is not logged
unless in `ALWAYS_LOGGED`)."""

ALWAYS_LOGGED = frozenset(("steps", "return", "epsilon", "learning_rate", "q_updates", "greedy_path_length"))
"""The series every ``tracking.series=all`` run logs, even when zero."""

CHARTED = ("steps", "greedy_path_length")
"""The series a default run logs (``tracking.series=charted``): the ends of stretches of equal values."""

SUMMARY_METRICS = (
    "episodes_to_convergence", "converged", "episodes_to_convergence_length", "converged_length",
    "episodes_to_convergence_identical", "converged_identical", "episodes_to_convergence_optimal", "converged_optimal",
    "path_length", "path_steps", "optimal_length", "path_optimal",
    "path_over_optimal", "train_seconds", "env_steps", "q_updates", "planning_updates", "n_episodes",
    "share_set_size", "share_set_length", "n_subtargets", "free_cells",
)
"""Per-run summary metrics, logged at step 0: every key of `qpp.learn.RunResult.summary` (these at least)."""

# --- artifacts ----------------------------------------------------------------------------------------------
CONFIG_ARTIFACT = "config.yaml"
COMMAND_ARTIFACT = "command.txt"
EPISODES_ARTIFACT = "episodes.csv.gz"
"""Every per-episode record of the run (`qpp.learn.RECORD_FIELDS`)."""
SOURCE_EPISODES_ARTIFACT = "source_" + EPISODES_ARTIFACT
Q_TABLE_ARTIFACT = "q_table.npy"
PATH_FIGURE = "path.png"
Q_FIGURE = "q_values.png"
