# @package algorithm
# Transplant: dynaq_classic + L, the paper's learning-rate schedule (docs/readings.md §4 L). Use with algorithm=q.
defaults:
  - /algorithm/dynaq_classic@_here_
  - _self_
name: dynaq_classic+L
learning_rate:
  schedule: paper
