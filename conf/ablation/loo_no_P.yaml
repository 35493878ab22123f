# @package algorithm
# Leave-one-out: dyna_sspfq without P. Use with algorithm=dyna_sspfq.
name: loo_no_P
apf:
  enabled: false
