# @package _global_
# Alternative readings of the paper's ambiguous formulas: q_pathnum, sspfq, dyna_sspfq under each reading, 50 seeds.
# python -m pipelines.train -m experiment=readings
# docs/readings.md §8's readings as sensitivities: the improved presets of Tables 1-3 (q_pathnum, sspfq, dyna_sspfq) on
# env1 under each alternative reading of conf/reading/, one at a time, seeds 0..49 (900 runs). The baseline
# q is untouched by every reading (its runs of table1..table3 stand); a reading that cannot act on a preset
# (P's reading on q_pathnum, D's on sspfq) gives that preset's default runs again, which the report marks
# n/a. The convergence criterion is a reading too; it needs no runs of its own (every run scores all three).
# The report's section "Readings" reads this experiment beside table1..table3.
defaults:
  - override /map: env1

experiment:
  name: readings

hydra:
  sweeper:
    params:
      algorithm: q_pathnum,sspfq,dyna_sspfq
      reading: mid_inverse,count_episodes,apf_successor,gamma_unclipped,dyna_1x5,dyna_5x20
      map: env1
      seed: range(0,50)
