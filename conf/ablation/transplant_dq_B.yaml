# @package algorithm
# Transplant: dynaq_classic + B, single-chain backtracking after every step (docs/readings.md §4 B). Use with
# algorithm=q.
defaults:
  - /algorithm/dynaq_classic@_here_
  - _self_
name: dynaq_classic+B
backtrack:
  enabled: true
