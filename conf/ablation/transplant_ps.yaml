# @package algorithm
# Transplant base: prioritized_sweeping, prioritized sweeping (Sutton & Barto 8.4), as it is (experiment
# transplant). Use with algorithm=q.
defaults:
  - /algorithm/prioritized_sweeping@_here_
  - _self_
