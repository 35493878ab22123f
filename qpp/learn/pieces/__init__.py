"""The paper's pieces (Chen & Wang), one module per switch: its formula, its paper reference, its state.

Per-step pieces (backtracking, dyna2, the sub-target bonus of subtargets, count_bonus) have an
``alloc(tables, algo, max_steps)`` returning a numba-compatible namedtuple (the switch's mode, its "off"
encoding and its workspaces) and the kernels ``qpp.learn.episode`` calls; the schedules (learning_rate,
pathnum) have the same ``alloc``; the between-episode pieces (share_set's C and S, subtargets' T and PT,
pathnum's Eq. 8) are classes with an ``alloc`` returning their after-episode hook (``qpp.learn.between``), and
potential_field's initial Q table is read by ``qpp.learn.loop`` before the first episode.
"""
