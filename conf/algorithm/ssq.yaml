# L + C + S: the shared single-chain library (paper 3.3).
defaults:
  - sq
  - _self_
name: ssq
chains:
  share: true
