# @package algorithm
# Ladder rung 03: q + L + C. Use with algorithm=q.
name: ladder_03_LC
learning_rate:
  schedule: paper
chains:
  enabled: true
