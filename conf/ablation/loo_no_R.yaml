# @package algorithm
# Leave-one-out: dyna_sspfq without R. Use with algorithm=dyna_sspfq.
name: loo_no_R
distance_reward:
  enabled: false
