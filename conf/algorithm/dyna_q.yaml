# q + D: the modified Dyna-2 with the known model (paper section 6). Table 4.
defaults:
  - q
  - _self_
name: dyna_q
dyna2:
  enabled: true
