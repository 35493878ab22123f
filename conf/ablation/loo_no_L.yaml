# @package algorithm
# Leave-one-out: dyna_sspfq without L. Use with algorithm=dyna_sspfq.
name: loo_no_L
learning_rate:
  schedule: constant
