"""The store itself: a cached client, SQLite stores created whole or not at all, and every existing file checked
once per process before MLflow opens it. A file that is not a store qpp created is never deleted or changed.

MLflow creates a new SQLite store's schema in place, in some forty migrations that SQLite does not run in one
transaction: a process killed (SIGKILL, Ctrl-C) in those seconds leaves a file that no later MLflow can open or
upgrade. And MLflow opens any SQLite file it is given and adds its tables to it. Here:

* :func:`create` builds the schema in a temporary file beside the store, which holds qpp's marker table
  (`_mlflow_sqlite.MARKER_TABLE`) until the schema is complete, and renames it into place: the store's path
  holds either nothing or a complete schema;
* :func:`check` looks at an existing file with sqlite3, read-only, before MLflow does. An absent file, a 0-byte
  one and an SQLite database that holds nothing (no table, index or mark of another program: what ``touch`` or
  a program that never wrote leaves) become a new store. A store qpp began and never finished (its marker) and
  that holds no runs is rebuilt. Everything else that is not a whole store of the installed MLflow's schema is
  refused with one line naming what was found, and left as it is (:class:`StoreError`): another program's
  database, a file that is not SQLite, a corrupt store (``PRAGMA quick_check``), one left half-migrated
  (``_alembic_tmp_*`` tables, no revision), one of another MLflow schema revision, one lacking tables or
  columns of the installed MLflow's schema (`_mlflow_sqlite.missing_tables`), one with several hard links.

:func:`check_store` runs :func:`check` once per process and file (its inode: a file replaced is checked again),
under the store's creation lock (`qpp.tracking.locks.creation_lock`); :func:`client` runs it before it makes a
client on an SQLite file, so no path opens a file MLflow would change.
"""

from __future__ import annotations

import functools
import logging
import os
import sqlite3
from pathlib import Path

from qpp.tracking.environment import configure_environment
from qpp.tracking.locks import (creation_lock, file_identity, file_lock, real_path, retry_busy,  # noqa: F401
                                store_message)
from qpp.tracking.storefile import (TMP_MARK, StoreError, _unlink_database, check, create,  # noqa: F401
                                    head_revision, identify, mlflow_version, verify)
from qpp.tracking.uri import TrackingError, resolve_uri, sqlite_path

log = logging.getLogger(__name__)

SQLITE_TIMEOUT = 60.0
"""Seconds an SQLite connection of the client waits for a lock another process holds (SQLite's default: 5)."""


def _check_uri(uri: str) -> None:
    """Before MLflow opens an SQLite file: a missing, empty or unfinished store made whole (`check_store`), any other
    file verified read-only (`verify`), once per process and file."""
    db = sqlite_path(uri)
    if db is None or checked(db):
        return
    real = real_path(db)
    if not real.is_file() or real.stat().st_size == 0:
        check_store(uri)
        return
    try:
        state = retry_busy(verify, real)
    except StoreError as e:
        raise TrackingError(f"tracking store: {e}") from None
    except sqlite3.Error as e:
        raise TrackingError(f"tracking store {real}: {e}") from None
    if state is None or state.marker:
        check_store(uri)


@functools.lru_cache(maxsize=8)
def client(uri: str):
    """A cached MlflowClient for `uri`; an SQLite file is checked first (`_check_uri`: created whole when absent,
    refused with a TrackingError when it is not a store of the installed MLflow)."""
    configure_environment()
    _check_uri(uri)
    from mlflow import MlflowClient

    if uri.startswith("sqlite:///") and "?" not in uri:
        uri += f"?timeout={SQLITE_TIMEOUT:g}"  # SQLite's own wait for a lock, before MLflow's busy_timeout is set
    return MlflowClient(tracking_uri=uri)


def remove_database(db: Path) -> None:
    """Remove a database file (and its journals) that this process created and could not finish."""
    client.cache_clear()  # a client on the removed file must not be reused
    _unlink_database(real_path(db))


# --------------------------------------------------------------------------------------------------
# Once per process and file, under the store's lock, with bounded retries


_CHECKED: set[tuple[str, int, int]] = set()
"""SQLite files (resolved path, device, inode) this process has checked (:func:`check`)."""


def forget() -> None:
    """Forget the stores this process has checked and its cached clients (a test that replaces a store)."""
    _CHECKED.clear()
    client.cache_clear()


def checked(db: Path) -> bool:
    """Whether this process has checked the file now at `db`."""
    return file_identity(db) in _CHECKED


def check_sqlite(db: Path) -> None:
    """:func:`check` once per process and file, under the store's creation lock; TrackingError."""
    if checked(db):
        return
    try:
        if db.exists():
            retry_busy(identify, real_path(db))  # before the lock file is made beside another program's file
        with creation_lock(db):
            if checked(db):
                return
            retry_busy(check, db)
            _CHECKED.add(file_identity(db))
    except StoreError as e:
        raise TrackingError(f"tracking store: {e}") from None
    client.cache_clear()  # a client made before a rebuild must not be reused


def check_store_folder(uri: str, db: Path) -> None:
    """TrackingError unless the SQLite store's folder exists (made) and it and the store can be written."""
    try:
        db.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise TrackingError(f"tracking.uri={uri}: cannot create the folder {db.parent} ({e.strerror})") from None
    for path in (db.parent, db):  # SQLite writes its journal beside the database
        if path.exists() and not os.access(path, os.W_OK):
            raise TrackingError(f"tracking.uri={uri}: {path} is read-only (SQLite needs to write the database "
                                "and its journal beside it)")


def check_store(uri: str) -> None:
    """Create a missing SQLite store whole, or refuse (TrackingError, one line) a file that is not a usable store
    of the installed MLflow (see the module doc); once per process and file. A no-op for servers."""
    db = sqlite_path(resolve_uri(uri))
    if db is None or checked(db):
        return
    check_store_folder(uri, db)
    try:
        check_sqlite(db)
    except OSError as e:
        raise TrackingError(f"tracking.uri={uri}: cannot write {e.filename or db}: {e.strerror or e}") from None
