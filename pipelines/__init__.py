"""Thin Hydra entry points over the qpp library (``python -m pipelines.train ...``)."""
