"""Learning: the shared loop (`train`), its numba kernels and one small module per improvement."""

from qpp.learn.loop import RECORD_FIELDS, RunResult, train, warmup

__all__ = ["RECORD_FIELDS", "RunResult", "train", "warmup"]
