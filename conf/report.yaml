# The report stage's primary config:  python -m pipelines.report
#   python -m pipelines.report report.experiments=[table1,table2] report.out=DIR tracking.uri=sqlite:////abs/mlflow.db
# Reads the runs from the MLflow store and writes <out>/REPORT.md, <out>/figures/*.png and <out>/tables/*.csv
# (<out> is replaced atomically; only a new or empty folder or a previous report's, never '.').
# Its sections are the comparisons listed below (conf/report/comparisons/, docs/comparisons.md), in this order;
# an experiment none of them names gets the default comparison against report.baseline.
defaults:
  - report_schema       # the typed schema (qpp/config/report.py)
  - tracking: sqlite    # where the runs are: the embedded SQLite store (default), or server
  - report/comparisons: [maps, table1, table2, table3, table4, criteria, table4_family, readings, ablation,
                         baselines, movingai, scaling, scaling_kinds, design_breaks, beyond, generalisation, transplant,
                         tuned]
  - _self_

# report.experiments, out, force, bootstrap (10000, in [1, 100_000]), seed (0) and baseline: the schema's defaults
# (qpp/config/report.py); `python -m pipelines.report --cfg job` shows them.

hydra:
  job:
    chdir: false
  run:
    dir: outputs/report/${now:%Y-%m-%d_%H-%M-%S}
