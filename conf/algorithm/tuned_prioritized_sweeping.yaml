# prioritized_sweeping tuned: the best of 60 Optuna trials on env1 (docs/fair-comparisons.md).
# Tuned prioritized_sweeping: written by `python -m pipelines.tune --presets prioritized_sweeping` (make study-full
# runs it; running it again resumes from the store and writes this file again). Do not edit: tune again. Protocol
# (docs/fair-comparisons.md, digest bd9c75b0c74d): Optuna TPE, sampler seed 0, 60 trials (trial 0: the preset's own
# values), each 5 runs on env1 (seeds 1000..1004, disjoint from the evaluation seeds 0..49), at most 500000
# environment steps a run; objective: mean episodes to convergence, a censored run counted as 2 x 2000 = 4000. Best:
# trial 39, objective 2.6 (the preset's own values: 16); MLflow experiment tune_prioritized_sweeping.
defaults:
  - prioritized_sweeping
  - _self_
name: tuned_prioritized_sweeping
alpha: 0.5771728114074601
epsilon:
  initial: 0.01837497610366431
model:
  n: 20
