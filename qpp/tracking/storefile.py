"""What an SQLite file at a store's path is, and making it a store: created whole or not at all, checked before
MLflow opens it, refused in one line when it is not a whole store of the installed MLflow (see
`qpp.tracking.store`'s module doc for the rules). Nothing here deletes or changes a file qpp did not create.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
import secrets
import sqlite3
from pathlib import Path

from qpp.tracking import _mlflow_sqlite as sq
from qpp.tracking.locks import real_path, store_message

log = logging.getLogger("qpp.tracking.store")

TMP_MARK = ".creating-"
"""Part of the name of a store being created: ``.<name>.creating-<pid>-<hex>`` beside it."""

head_revision = sq.head_revision


class StoreError(RuntimeError):
    """An existing file that cannot be used as a store as it is: one line saying what it is and what to do."""


def mlflow_version() -> str:
    """The installed MLflow's version (without importing it)."""
    from importlib.metadata import version

    return version("mlflow")


# --------------------------------------------------------------------------------------------------
# Creating a store


def _unlink_database(db: Path, ignored: type[OSError] = OSError) -> None:
    for path in (db, Path(f"{db}-journal"), Path(f"{db}-wal"), Path(f"{db}-shm")):
        with contextlib.suppress(ignored):
            path.unlink()


def _own_leftover(path: Path, db: Path) -> bool:
    """Whether `path` is a temporary store that a killed creation of `db` left: named as qpp names them, and
    empty or holding qpp's marker (or the journal of such a file, or of one already removed)."""
    name = re.fullmatch(rf"(\.{re.escape(db.name)}{TMP_MARK}\d+-[0-9a-f]{{8}})(-journal)?", path.name)
    if name is None:
        return False
    if name.group(2):
        return _own_leftover(path.with_name(name.group(1)), db) or not path.with_name(name.group(1)).exists()
    try:
        return path.stat().st_size == 0 or sq.inspect(path).marker
    except sqlite3.DatabaseError:  # torn by the kill mid-write: its journal beside it says it was being written
        return Path(f"{path}-journal").exists()
    except OSError:
        return False


def create(db: Path) -> None:
    """Create a store with MLflow's full schema at `db` (absent, or to be replaced): in a temporary file beside
    it that holds qpp's marker table until the schema is complete, renamed into place. The caller holds the
    store's creation lock."""
    db = real_path(db)
    sq.forget_engines(db)
    for stale in sorted(db.parent.glob(f".{db.name}{TMP_MARK}*"), reverse=True):  # a killed creation's
        if _own_leftover(stale, db):
            with contextlib.suppress(OSError):
                stale.unlink()
    tmp = db.parent / f".{db.name}{TMP_MARK}{os.getpid()}-{secrets.token_hex(4)}"
    try:
        try:
            sq.mark(tmp)
            sq.create_schema(tmp)
            sq.unmark(tmp)
        except (OSError, sqlite3.Error) as e:
            raise StoreError(f"cannot create the store {db}: {store_message(e)}") from None
        except Exception as e:  # noqa: BLE001 - MlflowException, SQLAlchemyError of MLflow's schema creation
            if "locked" in str(e).lower() or "busy" in str(e).lower():
                raise  # the caller's bounded retry
            raise StoreError(f"cannot create the store {db}: {store_message(e)}") from None
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        sq.remember_tables(tmp)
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


# --------------------------------------------------------------------------------------------------
# Checking an existing file


def _counts(state: sq.FileState) -> str:
    return f"{state.experiments} experiment{'s' * (state.experiments != 1)}, {state.runs} run{'s' * (state.runs != 1)}"


def _aside(db: Path) -> str:
    return f"move it aside (mv {db} {db}.broken) and start a new store"


def identify(db: Path) -> sq.FileState | None:
    """What the existing file `db` is, read-only, refusing (StoreError) what qpp must not open: not SQLite, or
    another program's database. None for a file that is to become a new store (0 bytes, or a database holding
    nothing). A locked database re-raises sqlite3's error (the caller's bounded retry)."""
    if db.stat().st_size == 0:
        return None
    try:
        state = sq.inspect(db)
    except sqlite3.DatabaseError as e:
        if "locked" in str(e) or "busy" in str(e):
            raise
        raise StoreError(f"{db} is not an SQLite database ({e}), so not a store: give tracking.uri another file "
                         f"(it is left as it is); if it is a damaged store, {_aside(db)} or restore a backup") from None
    if state.blank and not state.hot_journal and not Path(f"{db}-wal").exists():
        return None
    if not state.mlflow and not state.marker:
        names = sorted(state.tables)
        found = (f"tables {', '.join(names[:5])}{f' and {len(names) - 5} more' if len(names) > 5 else ''}"
                 if names else "no table but other schema objects or another program's mark")
        raise StoreError(f"{db} is not an MLflow store: an SQLite database with {found}; qpp leaves it as it is: "
                         "give tracking.uri a new file (sqlite:///PATH.db) or an MLflow store")
    links = db.stat().st_nlink
    if links > 1:
        raise StoreError(f"{db} has {links} hard links: SQLite keeps its journal beside each name, so writers "
                         "through two names can corrupt the store; use one name (a symbolic link is fine)")
    return state


def check(db: Path) -> None:
    """Make `db` a usable store of the installed MLflow, or raise StoreError (see the module doc). The caller
    holds the store's creation lock."""
    db = real_path(db)
    state = identify(db) if db.exists() else None
    if state is None:
        create(db)
        return
    try:
        if state.hot_journal:  # an MLflow store (identify): SQLite rolls the killed writer's journal back
            sq.roll_back(db)
        state = sq.inspect(db, quick_check=True)
    except sqlite3.DatabaseError as e:
        if "locked" in str(e) or "busy" in str(e):
            raise
        raise StoreError(f"{db} is corrupt ({e}); {_aside(db)}, or restore a backup") from None
    if state.marker:
        if state.runs == 0:
            log.warning("rebuilding the store %s (a creation of qpp's that never finished, no runs)", db)
            _unlink_database(db, FileNotFoundError)
            create(db)
            return
        raise StoreError(f"{db} holds qpp's creation marker and {_counts(state)}; back it up, then {_aside(db)}")
    assess(db, state)


def assess(db: Path, state: sq.FileState) -> None:
    """StoreError unless `state` (`identify`'s, or `inspect`'s with its quick check) is a whole store of the
    installed MLflow: sound, fully migrated, of its schema revision, with every table and column of its schema."""
    if not state.ok:
        raise StoreError(f"{db} is corrupt (PRAGMA quick_check: {(state.verdict or '')[:300]}); {_aside(db)}, "
                         "or restore a backup")
    leftovers = sorted(t for t in state.tables if t.startswith("_alembic_tmp_"))
    if leftovers or state.revision is None:
        what = f"leftover tables {', '.join(leftovers)}" if leftovers else "no alembic revision"
        raise StoreError(f"{db} was left half-created or half-migrated ({what}) and holds {_counts(state)}; qpp "
                         f"leaves it as it is: back it up, then try 'mlflow db upgrade sqlite:///{db}', or {_aside(db)}")
    head = head_revision()
    if state.revision != head:
        raise StoreError(f"{db} has MLflow schema revision {state.revision} ({_counts(state)}), but the installed "
                         f"MLflow {mlflow_version()} expects {head}: an older store is upgraded with 'mlflow db "
                         f"upgrade sqlite:///{db}' (after a backup); a newer one needs the MLflow that wrote it, or "
                         "use another store (tracking.uri=...)")
    missing = sq.missing_tables(state)
    if missing:
        more = f" and {len(missing) - 5} more" if len(missing) > 5 else ""
        raise StoreError(f"{db} is a damaged MLflow store: it lacks {', '.join(missing[:5])}{more} of the installed "
                         f"MLflow {mlflow_version()}'s schema ({_counts(state)}); restore a backup, or {_aside(db)}")


def verify(db: Path) -> sq.FileState | None:
    """Read-only: StoreError unless the existing, non-empty file `db` is a whole store of the installed MLflow (no
    quick check, no lock, nothing written: what a reader of the store, the report, needs before MLflow opens it).
    A store qpp began and never finished passes here (`check_store` rebuilds it). Returns `identify`'s state."""
    state = identify(real_path(db))
    if state is not None and not state.marker:
        assess(db, state)
    return state
