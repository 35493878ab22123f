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
"""`qpp.switches.information_class`: what the run's variant is told beyond rewards and its own transitions (none,
geometry, oracle; docs/readings.md §9), when the run carries it."""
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
TUNE_PROTOCOL = "qpp.tune.protocol"
"""Tuning trials only (`qpp.tune.study`): the digest of the trial's protocol."""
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

# per-episode record fields (the columns of episodes.csv, the rows of the training kernel's record)
EPISODE = "episode"
STEPS = "steps"
RETURN = "return"
EPSILON = "epsilon"
LEARNING_RATE = "learning_rate"
Q_UPDATES = "q_updates"
"""Also a summary metric: the run's total."""
PLANNING_UPDATES = "planning_updates"
"""Also a summary metric: the run's total."""
GREEDY_PATH_LENGTH = "greedy_path_length"
"""NaN when the greedy path misses the goal."""
REACHED_GOAL = "reached_goal"
SHARE_SET_SIZE = "share_set_size"
"""Also a summary metric: the final size."""
SHARE_SET_LENGTH = "share_set_length"
"""Also a summary metric: the final length."""
SUBTARGETS = "subtargets"

RECORD = (
    (EPISODE, int), (STEPS, int), (RETURN, float), (EPSILON, float), (LEARNING_RATE, float), (Q_UPDATES, int),
    (PLANNING_UPDATES, int), (GREEDY_PATH_LENGTH, int), (REACHED_GOAL, int), (SHARE_SET_SIZE, int),
    (SHARE_SET_LENGTH, int), (SUBTARGETS, int),
)
"""Every per-episode record of a run, in the order of the training kernel's record rows (`qpp.learn.episode`'s
``R_*`` indices), with the type episodes.csv writes it as (int fields as ints, NaN empty)."""
RECORD_FIELDS = tuple(name for name, _ in RECORD)
INT_RECORD_FIELDS = frozenset(name for name, kind in RECORD if kind is int)

SERIES = tuple(name for name in RECORD_FIELDS if name not in (EPISODE, REACHED_GOAL))
"""Per-episode records logged as ``train/<name>`` series with ``tracking.series=all`` (step = episode; NaN
entries skipped; a series that is zero in every episode, because its piece is switched off, is not logged
unless in `ALWAYS_LOGGED`)."""

ALWAYS_LOGGED = frozenset((STEPS, RETURN, EPSILON, LEARNING_RATE, Q_UPDATES, GREEDY_PATH_LENGTH))
"""The series every ``tracking.series=all`` run logs, even when zero."""

CHARTED = (STEPS, GREEDY_PATH_LENGTH)
"""The series a default run logs (``tracking.series=charted``): the ends of stretches of equal values."""

# summary metrics (step 0)
EPISODES_TO_CONVERGENCE = "episodes_to_convergence"
"""e* of the configured criterion; absent (None) when censored."""
CONVERGED = "converged"
PATH_LENGTH = "path_length"
PATH_STEPS = "path_steps"
OPTIMAL_LENGTH = "optimal_length"
PATH_OPTIMAL = "path_optimal"
PATH_OVER_OPTIMAL = "path_over_optimal"
TRAIN_SECONDS = "train_seconds"
ENV_STEPS = "env_steps"
N_EPISODES = "n_episodes"
N_SUBTARGETS = "n_subtargets"
FREE_CELLS = "free_cells"
EPISODE_CAP = "episode_cap"
"""The run's episode cap, logged when ``train.episodes_per_cell`` scales it with the map."""
STEP_BUDGET = "step_budget"
"""The run's step budget, logged when ``train.steps_per_cell_length`` scales it with the map."""

CRITERIA = ("length", "identical", "optimal")
"""The convergence criteria whose e* every run logs (`qpp.learn.convergence.CRITERIA`, checked equal by a test)."""


def e_star_metric(criterion: str) -> str:
    """The summary metric of e* under `criterion` (``episodes_to_convergence_<criterion>``)."""
    return f"{EPISODES_TO_CONVERGENCE}_{criterion}"


def converged_metric(criterion: str) -> str:
    """The summary metric of whether the run converged under `criterion` (``converged_<criterion>``, 0/1)."""
    return f"{CONVERGED}_{criterion}"


SUMMARY_METRICS = (
    EPISODES_TO_CONVERGENCE, CONVERGED, *(m for c in CRITERIA for m in (e_star_metric(c), converged_metric(c))),
    PATH_LENGTH, PATH_STEPS, OPTIMAL_LENGTH, PATH_OPTIMAL,
    PATH_OVER_OPTIMAL, TRAIN_SECONDS, ENV_STEPS, Q_UPDATES, PLANNING_UPDATES, N_EPISODES,
    SHARE_SET_SIZE, SHARE_SET_LENGTH, N_SUBTARGETS, FREE_CELLS,
)
"""Per-run summary metrics, logged at step 0: every key of `qpp.learn.RunResult.summary` (these at least; also
`SCALED_LIMITS` when the run's config scales them)."""

SCALED_LIMITS = (EPISODE_CAP, STEP_BUDGET)
"""The limits a run logs when ``train.episodes_per_cell`` / ``train.steps_per_cell_length`` set them from the map."""

# tuning trials' own metrics (`qpp.tune.study`; beside CONVERGED, ENV_STEPS and TRAIN_SECONDS, means over seeds)
TUNE_OBJECTIVE = "objective"
TUNE_RUNS = "runs"
TUNE_UPDATES = "updates"
TUNE_MEAN_CONVERGED = "mean_converged"
TUNE_EPISODES_SEED_PREFIX = "episodes_seed_"
"""``episodes_seed_<seed>``: e* of one seed's run, when it converged."""

# --- artifacts ----------------------------------------------------------------------------------------------
CONFIG_ARTIFACT = "config.yaml"
COMMAND_ARTIFACT = "command.txt"
EPISODES_ARTIFACT = "episodes.csv.gz"
"""Every per-episode record of the run (`qpp.learn.RECORD_FIELDS`)."""
SOURCE_EPISODES_ARTIFACT = "source_" + EPISODES_ARTIFACT
Q_TABLE_ARTIFACT = "q_table.npy"
PATH_FIGURE = "path.png"
Q_FIGURE = "q_values.png"
