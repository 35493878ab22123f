"""qpp: improved tabular Q-learning for grid path planning (Chen & Wang), as reusable research software."""

__version__ = "0.1.0"
