# Random maps of growing size: episodes, steps, updates and seconds against free cells.
scaling:
  title: "Scaling with map size"
  experiments: [scaling]
  renderer: scaling
  figures: []
  group: []
