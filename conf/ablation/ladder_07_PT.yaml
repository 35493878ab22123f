# @package algorithm
# Ladder rung 07: q + L + C + S + T + P + PT. Use with algorithm=q.
name: ladder_07_PT
learning_rate:
  schedule: paper
chains:
  enabled: true
  share: true
subtargets:
  enabled: true
  potential: true
apf:
  enabled: true
