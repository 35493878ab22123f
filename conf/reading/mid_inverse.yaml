# @package algorithm
# E between n_min and n_max: epsilon follows the baseline's initial / episode schedule (our reading: hold).
# An alternative reading of docs/readings.md §8.
epsilon:
  mid: inverse
