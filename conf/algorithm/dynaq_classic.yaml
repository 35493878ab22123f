# Classical baseline (not in the paper): Dyna-Q, Sutton & Barto 8.2, learned model, n uniform planning updates.
defaults:
  - q
  - _self_
name: dynaq_classic
model:
  kind: dynaq
  n: 10
