# q tuned: the best of 60 Optuna trials on env1 (docs/fair-comparisons.md).
# Tuned q: written by `python -m pipelines.tune --presets q` (make study-full runs it; running it again resumes from
# the store and writes this file again). Do not edit: tune again. Protocol (docs/fair-comparisons.md, digest
# 255ceb8c19de): Optuna TPE, sampler seed 0, 60 trials (trial 0: the preset's own values), each 5 runs on env1
# (seeds 1000..1004, disjoint from the evaluation seeds 0..49), at most 500000 environment steps a run; objective:
# mean episodes to convergence, a censored run counted as 2 x 2000 = 4000. Best: trial 44, objective 80.4 (the
# preset's own values: 245.2); MLflow experiment tune_q.
defaults:
  - q
  - _self_
name: tuned_q
alpha: 0.9924560046212473
epsilon:
  initial: 0.02338675599050763
