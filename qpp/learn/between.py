"""The between-episode pieces: switches C, S, T, PT and E, each with its `alloc` and its after-episode hook.

After each episode the training loop (``qpp.learn.loop.train``) calls the hook of every piece switched on, in the
order of `AFTER_EPISODE`: ``hook.after_episode(run)`` reads and writes the run's state (`Run`) and returns the
number of Q values it updated. A piece's class has ``alloc(tables, algo, max_steps)``, which returns its hook or
None when its switch is off; a hook whose ``uses_share_set`` is true makes the run keep the share-set
(``share_set.ShareSet``), whose own hook runs first: it adds the episode's chains before any piece reads them.
The per-step pieces are ``qpp.learn.episode``'s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from qpp.learn import episode as ep
from qpp.learn.core import Update, for_episode
from qpp.learn.pieces import pathnum, share_set, subtargets
from qpp.learn.result import RECORD_FIELDS

AFTER_EPISODE = (share_set.ChainUpdate, share_set.ShareUpdate, subtargets.Subtargets, subtargets.SubtargetField,
                 pathnum.PathNumber)
"""The between-episode pieces in the order their hooks run: C, S, T, PT, E."""

_ROW = {name: i for i, name in enumerate(RECORD_FIELDS)}


@dataclass
class Run:
    """What the between-episode pieces share: the Q table, the env tables, the variant, the kernels' groups
    (`ep.Pieces`), the memory of the episode that ended (`ep.Memory`) and the run's update; the share-set (`alloc`;
    None when no piece needs it), the sub-targets so far, and after each episode its number `e` and the sub-targets
    new in it."""

    Q: np.ndarray
    tables: Any
    algo: Any
    pieces: ep.Pieces
    mem: ep.Memory
    update: Update
    share: share_set.ShareSet | None = None
    subtargets: np.ndarray | None = None
    """bool (S,): every state that has been a sub-target (switch T)."""
    new_subtargets: np.ndarray | None = None
    """bool (S,): the sub-targets of episode `e` not seen before (T's hook sets it, PT's reads and clears it)."""
    e: int = 0

    @property
    def steps(self) -> int:
        """Steps of episode `e`."""
        return int(self.mem.stats[ep.STEPS])

    @property
    def reached(self) -> bool:
        """Whether episode `e` reached the goal."""
        return bool(self.mem.stats[ep.REACHED])

    def record(self, field: str, value: float) -> None:
        """Set episode `e`'s record `field` (of ``qpp.learn.result.RECORD_FIELDS``)."""
        self.mem.rec[_ROW[field], self.e - 1] = value

    def episode_update(self) -> Update:
        """The run's update at episode `e`'s learning rate and epsilon (an update between episodes learns at the
        rate of the episode that ended)."""
        rec = self.mem.rec
        return for_episode(self.update, float(rec[ep.R_LR, self.e - 1]), float(rec[ep.R_EPSILON, self.e - 1]))


def alloc(run: Run, max_steps: int) -> list:
    """The hooks of the pieces `run.algo` switches on, in order, the share-set's first when one of them needs it."""
    hooks = [h for h in (piece.alloc(run.tables, run.algo, max_steps) for piece in AFTER_EPISODE) if h is not None]
    run.subtargets = np.zeros(run.tables.n_states, dtype=np.bool_)
    if any(h.uses_share_set for h in hooks):
        run.share = share_set.ShareSet(run.tables)
        hooks.insert(0, run.share)
    return hooks


def after_episode(hooks: list, run: Run, e: int) -> int:
    """Every hook after episode `e`, in order; the number of Q values they updated."""
    run.e = e
    return sum(hook.after_episode(run) for hook in hooks)
