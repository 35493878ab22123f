# Every preset of "Beyond the paper" on held-out generated maps, and across them (rliable).
generalisation:
  title: "Generalisation: held-out maps"
  experiments: [generalisation]
  baseline: q
  renderer: generalisation
  figures: [pareto]                    # per map family: episodes against Q updates, classes marked
  controls: [{variant: memoriser_geo}]   # a control (qpp/controls.py), not a method: left out of the ranking
  group: [across]
