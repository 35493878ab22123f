# Baseline Q-learning (paper 7.1, docs/readings.md §3): alpha 0.3, gamma 0.95, epsilon = 1/episode, Q starts at 0.
defaults:
  - algorithm_schema
  - _self_
name: q
