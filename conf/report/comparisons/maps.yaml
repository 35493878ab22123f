# Figure 1: the paper's two maps, each with a learned greedy path of a run on it.
maps:
  title: "Figure 1: the maps"
  experiments: [table1, table2, table3, table4]
  runs: {map: [env1, env2]}
  renderer: maps
  figures: []
  group: []
