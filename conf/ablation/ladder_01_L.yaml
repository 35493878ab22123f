# @package algorithm
# Ladder rung 01: q + L. Use with algorithm=q.
name: ladder_01_L
learning_rate:
  schedule: paper
