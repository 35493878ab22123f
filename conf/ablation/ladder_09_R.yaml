# @package algorithm
# Ladder rung 09: q + L + C + S + T + P + PT + E + R. Use with algorithm=q.
name: ladder_09_R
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
