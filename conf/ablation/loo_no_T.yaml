# @package algorithm
# Leave-one-out: dyna_sspfq without T. Use with algorithm=dyna_sspfq.
name: loo_no_T
subtargets:
  enabled: false
