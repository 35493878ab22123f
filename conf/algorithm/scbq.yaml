# L + B: single-chain backtracking Q-learning (paper section 2).
defaults:
  - q
  - _self_
name: scbq
learning_rate:
  schedule: paper
backtrack:
  enabled: true
