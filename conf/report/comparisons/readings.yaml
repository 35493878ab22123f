# Every ambiguous formula's alternative reading as a sensitivity of Tables 1-3 (docs/readings.md §8).
readings:
  title: "Readings: every ambiguous formula as a sensitivity"
  experiments: [readings]
  renderer: readings
  options: {papers: [table1, table2, table3]}
  figures: []
  group: []
