# Tables 1-3 with each preset beside its tuned twin (python -m pipelines.tune), on env1 and a held-out map, and
# which of the tables' directions survive tuning both sides.
tuned:
  title: "Tuned baselines: Tables 1-3 with tuned configs"
  experiments: [tuned]
  renderer: tuned
  figures: [pareto]                    # per map: episodes against Q updates, default and tuned configs
  group: []
