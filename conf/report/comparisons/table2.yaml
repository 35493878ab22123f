# The paper's Table 2 beside ours (the paper's values: qpp/paper.py), its verdict and its figure.
table2:
  title: "Table 2"
  experiments: [table2]
  runs: {preset: [q, sspfq], map: [env1]}
  baseline: q
  renderer: paper_table
  options: {paper: table2}
  figures: []
  group: []
