# The paper's Table 4 beside ours (the paper's values: qpp/paper.py), its verdict and its figure.
table4:
  title: "Table 4"
  experiments: [table4]
  runs: {preset: [q, dyna_q], map: [env2]}
  baseline: q
  renderer: paper_table
  options: {paper: table4}
  figures: []
  group: []
