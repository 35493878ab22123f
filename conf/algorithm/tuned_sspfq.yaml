# sspfq tuned: the best of 60 Optuna trials on env1 (docs/fair-comparisons.md).
# Tuned sspfq: written by `python -m pipelines.tune --presets sspfq` (make study-full runs it; running it again
# resumes from the store and writes this file again). Do not edit: tune again. Protocol (docs/fair-comparisons.md,
# digest 86342242c96f): Optuna TPE, sampler seed 0, 60 trials (trial 0: the preset's own values), each 5 runs on
# env1 (seeds 1000..1004, disjoint from the evaluation seeds 0..49), at most 500000 environment steps a run;
# objective: mean episodes to convergence, a censored run counted as 2 x 2000 = 4000. Best: trial 50, objective 23.8
# (the preset's own values: 94.2); MLflow experiment tune_sspfq.
defaults:
  - sspfq
  - _self_
name: tuned_sspfq
epsilon:
  f_e: 8.909941468479145
  initial: 0.09492570285966401
  n_max: 118
  n_min: 3
  step_renew: 0.008597285059993855
learning_rate:
  lambda_a: 0.9484368223086773
