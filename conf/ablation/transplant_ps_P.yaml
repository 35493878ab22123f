# @package algorithm
# Transplant: prioritized_sweeping + P, the potential-field initial Q table (docs/readings.md §4 P). Use with
# algorithm=q.
defaults:
  - /algorithm/prioritized_sweeping@_here_
  - _self_
name: prioritized_sweeping+P
apf:
  enabled: true
