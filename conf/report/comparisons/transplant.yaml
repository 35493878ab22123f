# Each of the paper's improvements added alone to prioritized sweeping and to Dyna-Q: per map, the ratio to its base
# on episodes and on Q updates with a bootstrap 95% interval, and the sign across the three maps.
transplant:
  title: "Transplant: the paper's improvements added to the strongest classical methods"
  experiments: [transplant]
  renderer: transplant
  figures: [pareto]                    # per map: episodes against Q updates, every member, classes marked
  group: []
