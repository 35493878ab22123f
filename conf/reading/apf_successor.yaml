# @package algorithm
# SPEC 8, P: each (s, a) gets the potential of the cell it leads to (SPEC: every action of s gets U(s)).
apf:
  per: successor
