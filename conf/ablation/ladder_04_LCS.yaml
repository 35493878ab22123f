# @package algorithm
# Ladder rung 04: q + L + C + S. Use with algorithm=q.
name: ladder_04_LCS
learning_rate:
  schedule: paper
chains:
  enabled: true
  share: true
