# @package algorithm
# Leave-one-out: dyna_sspfq without E. Use with algorithm=dyna_sspfq.
name: loo_no_E
epsilon:
  schedule: inverse
