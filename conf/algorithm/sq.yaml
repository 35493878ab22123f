# L + C: Q-learning on the single-chain set (paper 3.1-3.2).
defaults:
  - q
  - _self_
name: sq
learning_rate:
  schedule: paper
chains:
  enabled: true
