# The ablation ladder and leave-one-out, per map, with each switch's effect.
ablation:
  title: "Ablations"
  experiments: [ablation_ladder, ablation_loo]
  renderer: ablation
  figures: []
  group: []
