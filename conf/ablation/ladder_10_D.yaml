# @package algorithm
# Ladder rung 10: q + L + C + S + T + P + PT + E + R + D. Use with algorithm=q.
name: ladder_10_D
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
distance_reward:
  enabled: true
dyna2:
  enabled: true
