# Classical baseline (not in the paper): prioritized sweeping, Sutton & Barto 8.4.
defaults:
  - q
  - _self_
name: prioritized_sweeping
model:
  kind: prioritized
  n: 10
  theta: 0.0001
