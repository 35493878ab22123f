# qpp primary config. One run:   python -m pipelines.train algorithm=sspfq map=env1 seed=3
# A paper table (multirun):      python -m pipelines.train -m experiment=table2
defaults:
  - base_config         # the typed schema (qpp/config/): wrong types are refused; every default is its own
  - algorithm: q        # the variant: a preset of conf/algorithm/ (q, sspfq, dyna_sspfq, ...)
  - ablation: none      # an optional delta on the preset (ladder_*, loo_*, transplant_*), see conf/ablation/
  - reading: none       # an alternative reading of an ambiguous formula (docs/readings.md §8), see conf/reading/
  - map: env1           # the grid: conf/map/ (env1, env2, Moving AI maps, movingai, random)
  - tracking: sqlite    # where runs go: the embedded SQLite store, or server
  - experiment: null    # a named sweep: conf/experiment/ (table1..table4, ablations, baselines)
  - override hydra/callbacks: qpp   # once-per-sweep work: MLflow schema and experiment, progress, summary
  - override hydra/sweeper: qpp     # the basic sweeper, checking a sweep's configs in a few composes
  - _self_

# seed, train (max_episodes 2000, ...), convergence (criterion length, patience 10, ...) and rerun: the schema's
# defaults (qpp/config/schema.py); `python -m pipelines.train --cfg job` shows them.

hydra:
  job:
    chdir: false
  run:
    dir: outputs/runs/${now:%Y-%m-%d_%H-%M-%S-%f}_${qpp.unique:}_${algorithm.name}_${map.name}_s${seed}
  sweep:
    dir: outputs/sweeps/${now:%Y-%m-%d_%H-%M-%S-%f}_${qpp.unique:}
    subdir: ${hydra.job.num}_${algorithm.name}_${map.name}_s${seed}
