"""Locks on a store's files and bounded retries while another process holds an SQLite store locked.

Every lock of a path-based store keys on the resolved file (`real_path`: symlinks followed), so two names of
one store (``s.db`` and a symlink ``link.db -> s.db``) share their locks; `file_identity` adds the inode, for
what a process remembers of a file whose name may come to hold another one.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

BUSY_RETRIES = (0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
"""Back-off (seconds) between the tries of an SQLite store that another process holds locked (busy)."""


def real_path(path: Path | str) -> Path:
    """`path` absolute with every symlink followed (as far as it exists): the one name of a file."""
    return Path(os.path.realpath(Path(path).expanduser().absolute()))


def file_identity(path: Path | str) -> tuple[str, int, int] | None:
    """(resolved path, device, inode) of an existing file; None when there is none."""
    real = real_path(path)
    try:
        st = real.stat()
    except OSError:
        return None
    return str(real), st.st_dev, st.st_ino


_HELD: dict[tuple[str, int], int] = {}
"""Locks this process holds (`file_lock`), per resolved path and thread, with their depth."""


@contextlib.contextmanager
def file_lock(path: Path) -> Iterator[None]:
    """An exclusive advisory lock on `path` (created), held for the block; a no-op where fcntl is missing.

    Re-entrant within a thread (flock would deadlock on a second descriptor of the same file)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    key = (str(real_path(path)), threading.get_ident())
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield
        finally:
            _HELD[key] -= 1
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        _HELD[key] = 1
        try:
            yield
        finally:
            del _HELD[key]
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def creation_lock(db: Path) -> contextlib.AbstractContextManager:
    """The lock held while the store `db`'s schema or an experiment of it is created or checked
    (``<resolved db>-lock``)."""
    return file_lock(Path(f"{real_path(db)}-lock"))


def store_message(e: BaseException) -> str:
    """The first line of a store error (SQLAlchemy's own text ends in the SQL statement and a link)."""
    inner = getattr(e, "orig", None)  # sqlalchemy: the DB-API error, e.g. "database or disk is full"
    text = str(inner) if inner is not None else str(getattr(e, "message", e))
    return " ".join(text.strip().splitlines()[0].split()) if text.strip() else type(e).__name__


def busy(e: BaseException) -> bool:
    """Whether `e` says that another process holds the SQLite store locked."""
    text = str(getattr(e, "orig", None) or e).lower()
    return "database is locked" in text or "database is busy" in text or "database table is locked" in text


def retry_busy(call: Any, *args: Any, **kwargs: Any) -> Any:
    """`call(*args, **kwargs)`, tried again after each of BUSY_RETRIES while the store answers that it is
    locked (a reader or writer of another process holds it longer than SQLite's own wait)."""
    for pause in (*BUSY_RETRIES, None):
        try:
            return call(*args, **kwargs)
        except Exception as e:  # noqa: BLE001 - MlflowException, SQLAlchemyError, sqlite3.Error
            if pause is None or not (busy(e) or (e.__cause__ is not None and busy(e.__cause__))):
                raise
            log.warning("tracking store busy (%s); trying again in %g s", store_message(e), pause)
            time.sleep(pause)
