# Where the optimum of Eq. 9-10's reward and discount misses the goal (value iteration), beside sspfq's runs.
design_breaks:
  title: "Where the paper's design breaks"
  experiments: [movingai, scaling]
  runs: {preset: [sspfq]}
  renderer: design_breaks
  figures: []
  group: []
