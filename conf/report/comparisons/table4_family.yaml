# Table 4 repeated on twenty env2 made from env1 by changing two cells.
table4_family:
  title: "Table 4 over a family of env2"
  experiments: [table4_family]
  baseline: q
  renderer: table4_family
  options: {paper: table4}
  figures: []
  group: []
