# The report stage's primary config:  python -m pipelines.report
#   python -m pipelines.report report.experiments=[table1,table2] report.out=DIR tracking.uri=sqlite:////abs/mlflow.db
# Reads the runs from the MLflow store and writes <out>/REPORT.md, <out>/figures/*.png and <out>/tables/*.csv
# (<out> is replaced atomically; only a new or empty folder or a previous report's, never '.').
defaults:
  - tracking: sqlite    # where the runs are: the embedded SQLite store (default), or server
  - _self_

report:
  experiments: null     # experiments to report, e.g. [table1,table2]; null: every experiment found in the store
  out: null             # output folder; null: outputs/report/<time>/ (printed). reports/ only with report.out=reports
  force: false          # replace a report that has sections this one would lose (e.g. a partial store over reports/)
  bootstrap: 10000      # bootstrap resamples of every 95% interval; in [1, 100_000] (qpp.config.bounds.REPORT_BOUNDS)
  seed: 0               # seed of the bootstrap draws; in [0, 2**63 - 1]

hydra:
  job:
    chdir: false
  run:
    dir: outputs/report/${now:%Y-%m-%d_%H-%M-%S}
