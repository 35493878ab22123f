"""The report's sections: one module each, with one entry function ``<name>_section(ctx) -> Section``.

In the report's order (`qpp.report.build.SECTIONS`, the one build-order list): `maps` (Figure 1),
`paper_tables` (Tables 1-4 with Figures 2-5), `criteria` (the three convergence criteria), `table4_family`
(Table 4 over a family of env2), `readings` (SPEC 8's readings as sensitivities), `ablation` (ladder and
leave-one-out, ending with `effects`), `baselines`, `movingai`, `scaling`, `design_breaks` (where Eq. 9-10's
optimum misses the goal), `beyond` (the map-aware presets) and `generalisation` (the same on held-out maps).
What they share (the `Context` and `Section`, per-variant statistics, markdown helpers, figures) is in
`qpp.report` itself.
"""
