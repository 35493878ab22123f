# q_pathnum tuned: the best of 60 Optuna trials on env1 (docs/fair-comparisons.md).
# Tuned q_pathnum: written by `python -m pipelines.tune --presets q_pathnum` (make study-full runs it; running it
# again resumes from the store and writes this file again). Do not edit: tune again. Protocol (docs/fair-
# comparisons.md, digest 2350e09eae4f): Optuna TPE, sampler seed 0, 60 trials (trial 0: the preset's own values),
# each 5 runs on env1 (seeds 1000..1004, disjoint from the evaluation seeds 0..49), at most 500000 environment steps
# a run; objective: mean episodes to convergence, a censored run counted as 2 x 2000 = 4000. Best: trial 4,
# objective 28.2 (the preset's own values: 79); MLflow experiment tune_q_pathnum.
defaults:
  - q_pathnum
  - _self_
name: tuned_q_pathnum
alpha: 0.8591315698733483
epsilon:
  f_e: 13.525365048105066
  initial: 0.12429810235032866
  n_max: 146
  n_min: 15
  step_renew: 0.4408986045349269
