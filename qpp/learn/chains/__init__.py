"""The single-chain set of one episode (paper 3.1): the pure-Python reference and its numba kernel, side by side.

``reference.py`` reads the paper's algorithm (and documents its readings and the fix to case iii);
``kernel.py`` computes the same chains on int states for the training loop (tests/test_chains.py compares them).
"""

from qpp.learn.chains.kernel import chain_set, episode_chains
from qpp.learn.chains.reference import ChainSetBuilder, drop_self_loops, loop_erase, single_chain_set

__all__ = ["ChainSetBuilder", "chain_set", "drop_self_loops", "episode_chains", "loop_erase", "single_chain_set"]
