# The qpp sweep bookkeeping (pipelines/train.py: SweepCallback): creates the MLflow schema and
# experiment once before any job, fills a cold numba cache, shows the sweep progress line and prints the
# sweep summary (finished / skipped / failed jobs), which also sets the exit status.
# conf/config.yaml selects it for every run and sweep.
qpp:
  _target_: pipelines.train.SweepCallback
