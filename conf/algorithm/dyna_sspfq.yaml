# sspfq + D: the paper's full algorithm. Table 3.
defaults:
  - sspfq
  - _self_
name: dyna_sspfq
dyna2:
  enabled: true
