"""Learning: the shared loop (`train`), its numba kernels and one small module per improvement.

Numba's on-disk cache (``cache=True``) is keyed on each kernel's own source file, not on the kernels it
calls, so an edit of ``core.py`` would leave ``episode.py``'s cached kernel stale. Before any kernel is
imported, :func:`_refresh_kernel_cache` hashes every source file of this package and drops the package's
numba cache when the hash changed since the cache was written. :func:`kernels_cached` tells whether a
`warmup` has filled the cache for these sources on this host since (a sweep's launching process then
leaves loading the kernels to the workers that run them).
"""

from __future__ import annotations

import hashlib
from pathlib import Path


_HERE = Path(__file__).resolve().parent
_CACHE = _HERE / "__pycache__"
_WARM_MARK = _CACHE / "qpp-kernels.warm"


def _digest() -> str:
    digest = hashlib.sha256()
    for source in sorted(_HERE.glob("*.py")):
        digest.update(source.name.encode() + b"\0" + source.read_bytes())
    return digest.hexdigest()


_DIGEST = _digest()


def _refresh_kernel_cache() -> None:
    stamp = _CACHE / "qpp-kernels.sha256"
    try:
        if stamp.read_text() == _DIGEST:
            return
    except OSError:
        pass
    try:
        _CACHE.mkdir(exist_ok=True)
        for stale in (*_CACHE.glob("*.nbi"), *_CACHE.glob("*.nbc"), _WARM_MARK):
            stale.unlink(missing_ok=True)
        stamp.write_text(_DIGEST)
    except OSError:  # a read-only install: numba then compiles in memory, which is always correct
        pass


def _warm_token() -> str:
    import platform

    import numba

    return f"{_DIGEST} numba {numba.__version__} on {platform.node()} {platform.machine()}"


def kernels_cached() -> bool:
    """True when `warmup` has compiled every kernel into numba's cache for these sources, this numba and
    this host (so loading them costs ~0.5 s, and parallel workers never compile them side by side)."""
    try:
        return _WARM_MARK.read_text() == _warm_token()
    except OSError:
        return False


def _mark_warm() -> None:
    try:
        _WARM_MARK.write_text(_warm_token())
    except OSError:  # read-only: kernels_cached stays False and callers warm up themselves
        pass


_refresh_kernel_cache()

from qpp.learn.loop import RECORD_FIELDS, RunResult, train, warmup  # noqa: E402

__all__ = ["RECORD_FIELDS", "RunResult", "kernels_cached", "train", "warmup"]
