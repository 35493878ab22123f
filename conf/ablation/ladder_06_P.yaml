# @package algorithm
# Ladder rung 06: q + L + C + S + T + P. Use with algorithm=q.
name: ladder_06_P
learning_rate:
  schedule: paper
chains:
  enabled: true
  share: true
subtargets:
  enabled: true
apf:
  enabled: true
