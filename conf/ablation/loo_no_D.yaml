# @package algorithm
# Leave-one-out: dyna_sspfq without D. Use with algorithm=dyna_sspfq.
name: loo_no_D
dyna2:
  enabled: false
