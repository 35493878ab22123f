# The paper's Table 1 beside ours (the paper's values: qpp/paper.py), its verdict and its figure.
table1:
  title: "Table 1"
  experiments: [table1]
  runs: {preset: [q_pathnum, q], map: [env1]}
  baseline: q
  renderer: paper_table
  options: {paper: table1}
  figures: []
  group: []
