# q + E: the path-number exploration rate (paper 5.1, Eq. 8). Table 1.
defaults:
  - q
  - _self_
name: q_pathnum
epsilon:
  schedule: pathnum
