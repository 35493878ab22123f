# Generated random obstacles at 30 % (a kind of the generalisation experiment).
# A generated map (conf/map/generated.yaml, qpp.maps.generate) of kind random with density: 0.3, one of the five
# kinds of the held-out generalisation experiment (conf/experiment/generalisation.yaml):
#   python -m pipelines.train map=gen_random30 map.seed=100 map.pair=2
defaults:
  - generated
  - _self_

kind: random
density: 0.3
