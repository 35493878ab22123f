# @package _global_
# Moving AI benchmark: the presets on the 3 packaged Moving AI maps over a fixed sample of scenarios, 4 and 8 moves.
# python -m pipelines.train -m experiment=movingai
# The Moving AI benchmark experiment (not in the paper): the presets on the project's three Moving AI maps
# over a fixed, seeded sample of their scenario lines (map.scen_sample=k takes the k-th line of
# qpp.maps.scenario_sample: start and goal from the .scen file), with 4 moves and with 8 moves (no corner
# cutting). Eq. 11 charges -1 per move, diagonal or not (map.diagonal_cost=1, the default), so runs are scored
# against the fewest-moves optimum of their move set; map.diagonal_cost=sqrt2 scales a move's reward by its
# length and scores against the octile optimum (the scenario's own length). The report names which.
# 6 presets x 3 maps x 5 scenarios x 2 move sets x 3 seeds = 540 runs. Each run is capped at 2 M environment
# steps (train.max_total_steps): a run stopped there is censored and counted as such in the report.
defaults:
  - override /map: maze-32-32-2

experiment:
  name: movingai

map:
  scen_index: null

train:
  max_total_steps: 2000000

hydra:
  sweeper:
    params:
      algorithm: q,sspfq,dyna_sspfq,dynaq_classic,prioritized_sweeping,watkins_q_lambda
      map: empty-8-8,maze-32-32-2,room-32-32-4
      map.scen_sample: range(0,5)
      map.moves: 4,8
      seed: range(0,3)
