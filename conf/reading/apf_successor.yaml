# @package algorithm
# P: each (s, a) gets the potential of the cell it leads to (our reading: every action of s gets U(s)).
# An alternative reading of docs/readings.md §8.
apf:
  per: successor
