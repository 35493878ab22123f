"""Classical baselines of the training loop (Sutton & Barto, 2nd ed.): Dyna-Q (8.2), prioritized sweeping (8.4)
and Watkins's Q(lambda) (12.10); each a per-step piece with its own `alloc` and kernels, called from
``qpp.learn.episode``."""
