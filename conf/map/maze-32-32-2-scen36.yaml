# maze-32-32-2, scenario line 36, 4 moves: a maze on which Eq. 9-10's optimum reaches the goal (transplant).
# maze-32-32-2 (packaged), line 36 of its scenario file, 4 moves: a 19-move problem on which the optimal policy of
# Eq. 9-10's reward and discount reaches the goal on the optimal path (`python -m pipelines.maps solve
# maze-32-32-2-scen36 --set algorithm.distance_reward.enabled=true`, value iteration). The default line 5 is one
# where it does not, as on 31 of the first 40 lines; 36 is the longest of the 9 where it does.
defaults:
  - maze-32-32-2
  - _self_
scen_index: 36
