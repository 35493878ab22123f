# Tables 1-4 re-scored under each of the three convergence criteria (docs/readings.md §2).
criteria:
  title: "Tables 1-4 under each convergence criterion"
  experiments: [table1, table2, table3, table4]
  renderer: criteria
  figures: []
  group: []
