# @package algorithm
# Transplant: prioritized_sweeping + D, the modified Dyna-2 with the known model (docs/readings.md §4 D). Use with
# algorithm=q.
defaults:
  - /algorithm/prioritized_sweeping@_here_
  - _self_
name: prioritized_sweeping+D
dyna2:
  enabled: true
