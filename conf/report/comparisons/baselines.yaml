# Classical baselines (Dyna-Q, prioritized sweeping, Watkins's Q(lambda)) beside q and dyna_sspfq on env1.
baselines:
  title: "Classical baselines"
  experiments: [baselines]
  baseline: q
  renderer: baselines
  options: {order: [q, dyna_sspfq, dynaq_classic, prioritized_sweeping, watkins_q_lambda]}
  figures: [episodes, pareto]
  group: [map]
