# Generated mazes and rooms of growing size: the scaling section's tables and figures, per map kind.
scaling_kinds:
  title: "Scaling with map size: generated mazes and rooms"
  experiments: [scaling_kinds]
  renderer: scaling
  figures: []
  group: []
