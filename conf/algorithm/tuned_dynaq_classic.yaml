# dynaq_classic tuned: the best of 60 Optuna trials on env1 (docs/fair-comparisons.md).
# Tuned dynaq_classic: written by `python -m pipelines.tune --presets dynaq_classic` (make study-full runs it;
# running it again resumes from the store and writes this file again). Do not edit: tune again. Protocol (docs/fair-
# comparisons.md, digest 787158cd309c): Optuna TPE, sampler seed 0, 60 trials (trial 0: the preset's own values),
# each 5 runs on env1 (seeds 1000..1004, disjoint from the evaluation seeds 0..49), at most 500000 environment steps
# a run; objective: mean episodes to convergence, a censored run counted as 2 x 2000 = 4000. Best: trial 52,
# objective 6.4 (the preset's own values: 90); MLflow experiment tune_dynaq_classic.
defaults:
  - dynaq_classic
  - _self_
name: tuned_dynaq_classic
alpha: 0.8138268780332668
epsilon:
  initial: 0.8365597995701978
model:
  n: 48
