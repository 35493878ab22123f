# @package algorithm
# Leave-one-out: dyna_sspfq without S. Use with algorithm=dyna_sspfq.
name: loo_no_S
chains:
  share: false
