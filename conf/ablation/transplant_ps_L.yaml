# @package algorithm
# Transplant: prioritized_sweeping + L, the paper's learning-rate schedule (docs/readings.md §4 L). Use with
# algorithm=q.
defaults:
  - /algorithm/prioritized_sweeping@_here_
  - _self_
name: prioritized_sweeping+L
learning_rate:
  schedule: paper
