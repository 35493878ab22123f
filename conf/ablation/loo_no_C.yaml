# @package algorithm
# Leave-one-out: dyna_sspfq without C. Use with algorithm=dyna_sspfq.
name: loo_no_C
chains:
  enabled: false
