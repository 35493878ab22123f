# @package algorithm
# Transplant: prioritized_sweeping + E, the path-number exploration rate (docs/readings.md §4 E). Use with
# algorithm=q.
defaults:
  - /algorithm/prioritized_sweeping@_here_
  - _self_
name: prioritized_sweeping+E
epsilon:
  schedule: pathnum
