# @package algorithm
# Leave-one-out: dyna_sspfq. Use with algorithm=dyna_sspfq.
name: loo_full
