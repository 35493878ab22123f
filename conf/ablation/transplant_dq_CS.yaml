# @package algorithm
# Transplant: dynaq_classic + C+S, the shared single-chain set and its SQ update, C and S together
# (docs/readings.md §4 C, §4 S). Use with algorithm=q.
defaults:
  - /algorithm/dynaq_classic@_here_
  - _self_
name: dynaq_classic+C+S
chains:
  enabled: true
  share: true
