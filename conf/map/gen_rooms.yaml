# Generated rooms of 3 x 3 cells with one-cell doors (a kind of the generalisation experiment).
# A generated map (conf/map/generated.yaml, qpp.maps.generate) of kind rooms with room: 3, one of the five
# kinds of the held-out generalisation experiment (conf/experiment/generalisation.yaml):
#   python -m pipelines.train map=gen_rooms map.seed=100 map.pair=2
defaults:
  - generated
  - _self_

kind: rooms
room: 3
