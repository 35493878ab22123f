# @package algorithm
# Ladder rung 02: q + L + B  (side branch: scbq; B is not part of sspfq). Use with algorithm=q.
name: ladder_02_LB
learning_rate:
  schedule: paper
backtrack:
  enabled: true
