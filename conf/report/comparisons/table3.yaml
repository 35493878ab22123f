# The paper's Table 3 beside ours (the paper's values: qpp/paper.py), its verdict and its figure.
table3:
  title: "Table 3"
  experiments: [table3]
  runs: {preset: [sspfq, dyna_sspfq], map: [env1]}
  baseline: sspfq
  renderer: paper_table
  options: {paper: table3}
  figures: []
  group: []
