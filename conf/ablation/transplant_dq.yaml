# @package algorithm
# Transplant base: dynaq_classic, Dyna-Q (Sutton & Barto 8.2), as it is (experiment transplant). Use with
# algorithm=q.
defaults:
  - /algorithm/dynaq_classic@_here_
  - _self_
