# @package algorithm
# Transplant: prioritized_sweeping + B, single-chain backtracking after every step (docs/readings.md §4 B). Use
# with algorithm=q.
defaults:
  - /algorithm/prioritized_sweeping@_here_
  - _self_
name: prioritized_sweeping+B
backtrack:
  enabled: true
