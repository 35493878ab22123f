"""Numba's on-disk cache of the learning kernels, kept in step with their sources; nothing here runs at import.

Numba's cache (``cache=True``) is keyed on each kernel's own source file, not on the kernels it calls, so an
edit of ``core.py`` would leave ``episode.py``'s cached kernel stale. :func:`refresh` hashes every source file
under ``qpp/learn/`` (subfolders included) and drops every numba cache file under it when the hash changed
since the cache was written; ``train`` and ``warmup`` call it once per process before any kernel runs (call it
yourself before calling a kernel directly). :func:`kernels_cached` tells whether a `warmup` has filled the
cache for these sources on this host since (a sweep's launching process then leaves loading the kernels to
the workers that run them).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

HERE = Path(__file__).resolve().parent
"""The learning package: every kernel's source is a .py file under it (its __pycache__ holds the stamps)."""
STAMP, WARM_MARK = "qpp-kernels.sha256", "qpp-kernels.warm"
"""File names, in HERE/__pycache__, of the sources' digest the cache was written for and of `mark_warm`'s mark."""
_REFRESHED = False


def digest() -> str:
    """sha256 over the relative path and bytes of every .py file under qpp/learn/, in path order."""
    h = hashlib.sha256()
    for source in sorted(HERE.rglob("*.py")):
        h.update(source.relative_to(HERE).as_posix().encode() + b"\0" + source.read_bytes())
    return h.hexdigest()


def refresh() -> None:
    """Drop numba's cache files under qpp/learn/ when any source changed since they were written (once a process)."""
    global _REFRESHED
    if _REFRESHED:
        return
    _REFRESHED = True
    current = digest()
    cache = HERE / "__pycache__"
    try:
        if (cache / STAMP).read_text() == current:
            return
    except OSError:
        pass
    try:
        cache.mkdir(exist_ok=True)
        for folder in HERE.rglob("__pycache__"):
            for stale in (*folder.glob("*.nbi"), *folder.glob("*.nbc")):
                stale.unlink(missing_ok=True)
        (cache / WARM_MARK).unlink(missing_ok=True)
        (cache / STAMP).write_text(current)
    except OSError:  # a read-only install: numba then compiles in memory, which is always correct
        pass


def _warm_token() -> str:
    import platform

    import numba

    return f"{digest()} numba {numba.__version__} on {platform.node()} {platform.machine()}"


def kernels_cached() -> bool:
    """True when `warmup` has compiled every kernel into numba's cache for these sources, this numba and
    this host (so loading them costs ~0.5 s, and parallel workers never compile them side by side)."""
    try:
        return (HERE / "__pycache__" / WARM_MARK).read_text() == _warm_token()
    except OSError:
        return False


def mark_warm() -> None:
    """Record that every kernel is in the cache for these sources (`kernels_cached` then says so)."""
    try:
        (HERE / "__pycache__" / WARM_MARK).write_text(_warm_token())
    except OSError:  # read-only: kernels_cached stays False and callers warm up themselves
        pass
