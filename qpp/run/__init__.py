"""One run of qpp: prepare it, check it, record it as one MLflow run, write its files.

* `checks`: the checks of a job before it runs (config values, maps, folder names, writable folders);
* `plan`: `prepare` a run (`RunPlan`: maps, resolved tracking URI, run key, params, tags) and open its experiment;
* `lifecycle`: the tracked run as a context manager (run key held, run created, ended FINISHED, FAILED or
  KILLED; SIGTERM as an interrupt; the launching process watched);
* `artifacts`: the files of a run (episodes CSV, summary.json, figures, command.txt) and its logged series;
* `job`: `run_job`, one job as one MLflow run, and the run's body `train_and_log`.

The names of everything a run writes are in `qpp.tracking.schema`.
"""

from qpp.run.artifacts import (EPISODES_FILE, SUMMARY_FILE, command_argv, command_text, logged_series, run_ends,
                               write_episodes_csv, write_summary_json)
from qpp.run.checks import (FOLDER_ERRNOS, NAME_KEYS, DivergedError, OutputError, check_artifact_root, check_config,
                            check_name, check_names, check_values, check_writable, load_maps)
from qpp.run.job import COMPILING, progress_enabled, run_job, train_and_log, warm_kernels, warm_worker
from qpp.run.lifecycle import Terminated, TrackedRun, interrupt_behind, sigterm_as_interrupt, tracked_run
from qpp.run.plan import RunPlan, experiment_label, open_experiment, prepare, run_description, switches_on

__all__ = [
    "COMPILING", "DivergedError", "EPISODES_FILE", "FOLDER_ERRNOS", "NAME_KEYS", "OutputError", "RunPlan",
    "SUMMARY_FILE",
    "Terminated", "TrackedRun", "check_artifact_root", "check_config", "check_name", "check_names", "check_values",
    "check_writable", "command_argv", "command_text", "experiment_label", "interrupt_behind", "load_maps",
    "logged_series", "open_experiment", "prepare", "progress_enabled", "run_description", "run_ends", "run_job",
    "sigterm_as_interrupt", "switches_on", "tracked_run", "train_and_log", "warm_kernels", "warm_worker",
    "write_episodes_csv",
    "write_summary_json",
]
