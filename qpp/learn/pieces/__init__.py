"""The paper's pieces (Chen & Wang), one module per switch: its formula, its paper reference, its state.

Per-step pieces (backtracking, dyna2, the sub-target bonus of subtargets, count_bonus) have an
``alloc(tables, algo, max_steps)`` returning a numba-compatible namedtuple (the switch's mode, its "off"
encoding and its workspaces) and the kernels ``qpp.learn.episode`` calls; the schedules (learning_rate,
pathnum) have the same ``alloc``; episode-level pieces (share_set, subtargets, pathnum's Eq. 8,
potential_field) run in Python from ``qpp.learn.loop``.
"""
