# The Moving AI benchmark maps: per map, scenario and preset, and across all problems (rliable).
movingai:
  title: "Moving AI benchmark maps"
  experiments: [movingai]
  baseline: q
  renderer: movingai
  figures: [episodes, pareto]
  group: [map_family, across]
