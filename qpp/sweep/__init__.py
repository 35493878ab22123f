"""Sweeps of qpp runs under Hydra: the callback of every run and sweep, the jobs' markers, progress, summary.

* `callback`: `SweepCallback` (conf/hydra/callbacks/qpp.yaml) and the sweep summary;
* `markers`: the outcome each job leaves in the sweep folder;
* `progress`: the progress bar or line, and the launching process's sweep state `SWEEP`;
* `overrides`: what a sweep's overrides expand to (number of jobs, folder names, a folder of maps);
* `task`: a Hydra job of the training entry point (single run or sweep job) and the command's exit status.
"""

from qpp.sweep.callback import SweepCallback, reap_sweep, summarize_sweep, without_hydra
from qpp.sweep.markers import MARKERS, count_outcomes, marker_dir, read_markers, write_marker
from qpp.sweep.overrides import MAPS_DIR_KEPT, check_maps_dir, check_sweep_names, count_jobs, expand_maps_dir
from qpp.sweep.progress import LAUNCHER_LOGGERS, SWEEP, SweepState, progress_line, quiet_launchers
from qpp.sweep.task import exit_status, folder_error, in_multirun, interrupted, single_job, sweep_job

__all__ = [
    "LAUNCHER_LOGGERS", "MAPS_DIR_KEPT", "MARKERS", "SWEEP", "SweepCallback", "SweepState", "check_maps_dir",
    "check_sweep_names", "count_jobs", "count_outcomes", "exit_status", "expand_maps_dir", "folder_error",
    "in_multirun", "interrupted", "marker_dir", "progress_line", "quiet_launchers", "read_markers", "reap_sweep",
    "single_job", "summarize_sweep", "sweep_job", "without_hydra", "write_marker",
]
