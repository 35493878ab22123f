# @package algorithm
# Transplant: prioritized_sweeping + C+S, the shared single-chain set and its SQ update, C and S together
# (docs/readings.md §4 C, §4 S). Use with algorithm=q.
defaults:
  - /algorithm/prioritized_sweeping@_here_
  - _self_
name: prioritized_sweeping+C+S
chains:
  enabled: true
  share: true
