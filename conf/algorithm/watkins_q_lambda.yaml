# Classical baseline (not in the paper): Watkins's Q(lambda), replacing traces, Sutton & Barto 12.10.
defaults:
  - q
  - _self_
name: watkins_q_lambda
traces:
  enabled: true
  lam: 0.9
