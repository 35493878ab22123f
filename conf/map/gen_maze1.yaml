# Generated maze with corridors 1 cell wide (a kind of the generalisation experiment).
# A generated map (conf/map/generated.yaml, qpp.maps.generate) of kind maze with corridor: 1, one of the five
# kinds of the held-out generalisation experiment (conf/experiment/generalisation.yaml):
#   python -m pipelines.train map=gen_maze1 map.seed=100 map.pair=2
defaults:
  - generated
  - _self_

kind: maze
corridor: 1
