"""qpp: improved tabular Q-learning for grid path planning (Chen & Wang), as reusable research software."""

__version__ = "0.1.0"


def runs(experiment, uri=None, conf_dir=None):
    """The runs of an experiment (or several) as one tidy pandas DataFrame, a row per run: `qpp.frame.runs`."""
    from qpp.frame import runs as frame

    return frame(experiment, uri=uri, conf_dir=conf_dir)
