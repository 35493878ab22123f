# @package algorithm
# Transplant: dynaq_classic + P, the potential-field initial Q table (docs/readings.md §4 P). Use with
# algorithm=q.
defaults:
  - /algorithm/dynaq_classic@_here_
  - _self_
name: dynaq_classic+P
apf:
  enabled: true
