# The map-aware presets beside the paper's and the classical ones, per problem, and across problems (rliable).
beyond:
  title: "Beyond the paper"
  experiments: [beyond, beyond_env1, beyond_random]
  baseline: q
  renderer: beyond
  figures: [pareto]                    # per map family: episodes against Q updates, classes marked
  controls: [{variant: memoriser_geo}]   # a control (qpp/controls.py), not a method: left out of the ranking
  group: [across]
