# dyna_sspfq tuned: the best of 60 Optuna trials on env1 (docs/fair-comparisons.md).
# Tuned dyna_sspfq: written by `python -m pipelines.tune --presets dyna_sspfq` (make study-full runs it; running it
# again resumes from the store and writes this file again). Do not edit: tune again. Protocol (docs/fair-
# comparisons.md, digest b1dae798376d): Optuna TPE, sampler seed 0, 60 trials (trial 0: the preset's own values),
# each 5 runs on env1 (seeds 1000..1004, disjoint from the evaluation seeds 0..49), at most 500000 environment steps
# a run; objective: mean episodes to convergence, a censored run counted as 2 x 2000 = 4000. Best: trial 59,
# objective 6.6 (the preset's own values: 54.8); MLflow experiment tune_dyna_sspfq.
defaults:
  - dyna_sspfq
  - _self_
name: tuned_dyna_sspfq
dyna2:
  depth: 16
  rollouts: 2
epsilon:
  f_e: 154.64006968929218
  initial: 0.04035370950875915
  n_max: 82
  n_min: 7
  step_renew: 0.023116048924353885
learning_rate:
  lambda_a: 0.5918777381135526
