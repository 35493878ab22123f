# @package algorithm
# Ladder rung 08: q + L + C + S + T + P + PT + E. Use with algorithm=q.
name: ladder_08_E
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
epsilon:
  schedule: pathnum
