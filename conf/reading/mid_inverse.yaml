# @package algorithm
# SPEC 8, E between n_min and n_max: epsilon follows the baseline's initial / episode schedule (SPEC: hold).
epsilon:
  mid: inverse
