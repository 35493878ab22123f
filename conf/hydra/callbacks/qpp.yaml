# The qpp run and sweep bookkeeping (qpp/sweep/callback.py: SweepCallback): checks and prepares a single run
# before Hydra makes its folder; creates a sweep's MLflow schema and experiment once before any job, fills a
# cold numba cache, shows the sweep progress line and prints the sweep summary (finished / skipped / failed
# jobs), which also sets the exit status. conf/config.yaml selects it for every run and sweep.
qpp:
  _target_: qpp.sweep.SweepCallback
