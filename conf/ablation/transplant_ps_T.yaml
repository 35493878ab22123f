# @package algorithm
# Transplant: prioritized_sweeping + T, sub-targets from the share-set (docs/readings.md §4 T). Use with
# algorithm=q.
defaults:
  - /algorithm/prioritized_sweeping@_here_
  - _self_
name: prioritized_sweeping+T
subtargets:
  enabled: true
