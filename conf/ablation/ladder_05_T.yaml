# @package algorithm
# Ladder rung 05: q + L + C + S + T. Use with algorithm=q.
name: ladder_05_T
learning_rate:
  schedule: paper
chains:
  enabled: true
  share: true
subtargets:
  enabled: true
