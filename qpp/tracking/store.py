"""The store itself: a cached client, crash-safe SQLite stores created whole or not at all and checked once
per process, and bounded retries while another process holds the store locked.

MLflow creates a new SQLite store's schema in place, in some forty migrations that SQLite does not run in
one transaction: a process killed (SIGKILL, Ctrl-C) in those seconds leaves a file that no later MLflow can
open or upgrade ("duplicate column name", "table ... already exists", ``_alembic_tmp_*`` tables). Here:

* :func:`create` builds the schema in a temporary file beside the store and renames it into place, so the
  store's path holds either nothing or a complete schema (a killed creation leaves only the temporary file,
  removed by the next creation);
* :func:`check` looks at an existing store with sqlite3 before MLflow does: ``PRAGMA quick_check``, the
  alembic revision against the installed MLflow's, leftover ``_alembic_tmp_*`` tables. A half-created store
  that holds no runs is rebuilt; one that holds runs, a corrupt one and one of another MLflow schema version
  are refused with one line saying how to recover (:class:`StoreError`).

:func:`check_store` runs :func:`check` once per process and store, under the store's creation lock
(``<db>-lock``, the lock `qpp.tracking.experiments.ensure_experiment` holds too).
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import secrets
import sqlite3
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from qpp.tracking import _mlflow
from qpp.tracking.environment import configure_environment
from qpp.tracking.uri import TrackingError, resolve_uri, sqlite_path

log = logging.getLogger(__name__)

TMP_MARK = ".creating-"
"""Part of the name of a store being created: ``.<name>.creating-<pid>-<hex>`` beside it."""

SQLITE_TIMEOUT = 60.0
"""Seconds an SQLite connection of the client waits for a lock another process holds (SQLite's default: 5)."""

BUSY_RETRIES = (0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
"""Back-off (seconds) between the tries of an SQLite store that another process holds locked (busy)."""

head_revision = _mlflow.head_revision


class StoreError(RuntimeError):
    """An existing SQLite store that cannot be used as it is (corrupt, half-migrated with runs, another MLflow
    schema version): one line, with what to do."""


@functools.lru_cache(maxsize=8)
def client(uri: str):
    """A cached MlflowClient for `uri` (creating it on a new SQLite file creates the schema)."""
    configure_environment()
    from mlflow import MlflowClient

    if uri.startswith("sqlite:///") and "?" not in uri:
        uri += f"?timeout={SQLITE_TIMEOUT:g}"  # SQLite's own wait for a lock, before MLflow's busy_timeout is set
    return MlflowClient(tracking_uri=uri)


def mlflow_version() -> str:
    """The installed MLflow's version (without importing it)."""
    from importlib.metadata import version

    return version("mlflow")


def store_message(e: BaseException) -> str:
    """The first line of a store error (SQLAlchemy's own text ends in the SQL statement and a link)."""
    inner = getattr(e, "orig", None)  # sqlalchemy: the DB-API error, e.g. "database or disk is full"
    text = str(inner) if inner is not None else str(getattr(e, "message", e))
    return " ".join(text.strip().splitlines()[0].split()) if text.strip() else type(e).__name__


# --------------------------------------------------------------------------------------------------
# Creating and checking an SQLite store


def _unlink_database(db: Path, ignored: type[OSError] = OSError) -> None:
    for path in (db, Path(f"{db}-journal"), Path(f"{db}-wal"), Path(f"{db}-shm")):
        with contextlib.suppress(ignored):
            path.unlink()


def create(db: Path) -> None:
    """Create a store with MLflow's full schema at `db` (absent, or to be replaced): in a temporary file beside
    it, renamed into place once complete."""
    _mlflow.forget_engines(db)
    for stale in db.parent.glob(f".{db.name}{TMP_MARK}*"):  # left by a creation that was killed
        with contextlib.suppress(OSError):
            stale.unlink()
    tmp = db.parent / f".{db.name}{TMP_MARK}{os.getpid()}-{secrets.token_hex(4)}"
    try:
        _mlflow.create_schema(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, db)
        with contextlib.suppress(OSError):
            fd = os.open(db.parent, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
    finally:
        for path in (tmp, Path(f"{tmp}-journal")):
            with contextlib.suppress(OSError):
                path.unlink()


def check(db: Path) -> None:
    """Make `db` a usable store of the installed MLflow, or raise StoreError (see the module doc).

    An absent or empty file is created (:func:`create`); a half-created store without runs is rebuilt."""
    if not db.exists() or db.stat().st_size == 0:
        create(db)
        return
    try:
        state = _mlflow.sqlite_state(db)
    except sqlite3.DatabaseError as e:
        if "locked" in str(e) or "busy" in str(e):
            raise  # the caller's bounded retry
        raise StoreError(f"{db} is not a usable SQLite database ({e}); move it aside (mv {db} {db}.broken) "
                         "and start again, or restore a backup") from None
    if not state["ok"]:
        raise StoreError(f"{db} is corrupt (PRAGMA quick_check: {state['verdict'][:300]}); move it aside "
                         f"(mv {db} {db}.broken) and start again, or restore a backup")
    head = head_revision()
    leftovers = sorted(t for t in state["tables"] if t.startswith("_alembic_tmp_"))
    if state["revision"] == head and not leftovers:
        return
    half = bool(leftovers) or state["revision"] is None
    if state["runs"] == 0:
        log.warning("rebuilding the store %s (%s, no runs)", db,
                    "half-created" if half else f"schema {state['revision']}, not {head}")
        _unlink_database(db, FileNotFoundError)
        create(db)
        return
    if half:
        what = f"leftover tables {', '.join(leftovers)}" if leftovers else "no alembic revision"
        raise StoreError(f"{db} was left half-created or half-migrated ({what}) and holds {state['runs']} runs; "
                         f"back it up, then try 'mlflow db upgrade sqlite:///{db}', or move it aside "
                         f"(mv {db} {db}.broken) and start a new store")
    raise StoreError(f"{db} has MLflow schema revision {state['revision']}, but the installed MLflow "
                     f"{mlflow_version()} expects {head}: an older store is upgraded with 'mlflow db upgrade "
                     f"sqlite:///{db}' (after a backup); a newer one needs the MLflow that wrote it, or use "
                     "another store (tracking.uri=...)")


def remove_database(db: Path) -> None:
    """Remove a database file (and its journals) that this process created and could not finish."""
    client.cache_clear()  # a client on the removed file must not be reused
    _unlink_database(db)


# --------------------------------------------------------------------------------------------------
# Once per process, under the store's lock, with bounded retries


_CHECKED: set[str] = set()
"""SQLite stores this process has checked (:func:`check`): once a process, under the creation lock."""


def forget() -> None:
    """Forget the stores this process has checked and its cached clients (a test that replaces a store)."""
    _CHECKED.clear()
    client.cache_clear()


@contextlib.contextmanager
def file_lock(path: Path) -> Iterator[None]:
    """An exclusive advisory lock on `path` (created), held for the block; a no-op where fcntl is missing."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def creation_lock(db: Path) -> contextlib.AbstractContextManager:
    """The lock held while the store `db`'s schema or an experiment of it is created (``<db>-lock``)."""
    return file_lock(Path(str(db) + "-lock"))


def _busy(e: BaseException) -> bool:
    text = str(getattr(e, "orig", None) or e).lower()
    return "database is locked" in text or "database is busy" in text or "database table is locked" in text


def retry_busy(call: Any, *args: Any, **kwargs: Any) -> Any:
    """`call(*args, **kwargs)`, tried again after each of BUSY_RETRIES while the store answers that it is
    locked (a reader or writer of another process holds it longer than SQLite's own wait)."""
    for pause in (*BUSY_RETRIES, None):
        try:
            return call(*args, **kwargs)
        except Exception as e:  # noqa: BLE001 - MlflowException, SQLAlchemyError, sqlite3.Error
            if pause is None or not (_busy(e) or (e.__cause__ is not None and _busy(e.__cause__))):
                raise
            log.warning("tracking store busy (%s); trying again in %g s", store_message(e), pause)
            time.sleep(pause)


def check_sqlite(db: Path) -> None:
    """:func:`check` once per process and store (the caller holds the store's lock); TrackingError."""
    if str(db) in _CHECKED:
        return
    try:
        retry_busy(check, db)
    except StoreError as e:
        raise TrackingError(f"tracking store: {e}") from None
    client.cache_clear()  # a client made before a rebuild must not be reused
    _CHECKED.add(str(db))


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
    """Refuse (TrackingError, one line) a corrupt or half-created SQLite store or one of another MLflow schema,
    and create a missing one whole; once per process. A no-op for servers."""
    db = sqlite_path(resolve_uri(uri))
    if db is None or str(db) in _CHECKED:
        return
    check_store_folder(uri, db)
    try:
        with creation_lock(db):
            check_sqlite(db)
    except OSError as e:
        raise TrackingError(f"tracking.uri={uri}: cannot write {e.filename or db}: {e.strerror or e}") from None
