"""Learning: the shared loop (`train`), its numba kernels and one small module per improvement.

Numba's on-disk cache (``cache=True``) is keyed on each kernel's own source file, not on the kernels it
calls, so an edit of ``core.py`` would leave ``episode.py``'s cached kernel stale. Before any kernel is
imported, :func:`_refresh_kernel_cache` hashes every source file of this package and drops the package's
numba cache when the hash changed since the cache was written.
"""

from __future__ import annotations

import hashlib
from pathlib import Path


def _refresh_kernel_cache() -> None:
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for source in sorted(here.glob("*.py")):
        digest.update(source.name.encode() + b"\0" + source.read_bytes())
    cache = here / "__pycache__"
    stamp = cache / "qpp-kernels.sha256"
    try:
        if stamp.read_text() == digest.hexdigest():
            return
    except OSError:
        pass
    try:
        cache.mkdir(exist_ok=True)
        for stale in (*cache.glob("*.nbi"), *cache.glob("*.nbc")):
            stale.unlink(missing_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:  # a read-only install: numba then compiles in memory, which is always correct
        pass


_refresh_kernel_cache()

from qpp.learn.loop import RECORD_FIELDS, RunResult, train, warmup  # noqa: E402

__all__ = ["RECORD_FIELDS", "RunResult", "train", "warmup"]
