# @package algorithm
# Leave-one-out: dyna_sspfq without PT. Use with algorithm=dyna_sspfq.
name: loo_no_PT
subtargets:
  potential: false
