"""Crash-safe SQLite stores: created whole or not at all, and checked once before any job.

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

The caller (`qpp.tracking.ensure_experiment`) holds the store's creation lock around both.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import secrets
import sqlite3
from pathlib import Path

__all__ = ["StoreError", "check", "create", "head_revision"]

log = logging.getLogger(__name__)

TMP_MARK = ".creating-"
"""Part of the name of a store being created: ``.<name>.creating-<pid>-<hex>`` beside it."""


class StoreError(RuntimeError):
    """An existing SQLite store that cannot be used as it is (corrupt, half-migrated with runs, another MLflow
    schema version): one line, with what to do."""


@functools.lru_cache(maxsize=1)
def head_revision() -> str:
    """The alembic revision of the schema the installed MLflow creates and expects.

    Read from MLflow's migration scripts (``revision`` and ``down_revision`` of each) without importing
    MLflow (~1.6 s, which a sweep's launching process avoids); MLflow's own function when that fails."""
    import importlib.util
    import re

    spec = importlib.util.find_spec("mlflow")
    folder = Path(next(iter(spec.submodule_search_locations or []), "")) / "store" / "db_migrations" / "versions"
    revisions, parents = set(), set()
    for path in folder.glob("*.py"):
        text = path.read_text()
        rev = re.search(r"^revision\s*=\s*['\"](\w+)['\"]", text, re.M)
        if rev:
            revisions.add(rev.group(1))
            down = re.search(r"^down_revision\s*=\s*(.+)$", text, re.M)
            parents.update(re.findall(r"['\"](\w+)['\"]", down.group(1)) if down else ())
    heads = revisions - parents
    if len(heads) == 1:
        return heads.pop()
    from mlflow.store.db.utils import _get_latest_schema_revision

    return _get_latest_schema_revision()


def _mlflow_version() -> str:
    from importlib.metadata import version

    return version("mlflow")


def _forget_engines(db: Path) -> None:
    """Dispose of MLflow's cached SQLAlchemy engines on `db` (their pooled connections would go on reading and
    writing a replaced file)."""
    import sys

    if "mlflow.store.tracking.sqlalchemy_store" not in sys.modules:
        return
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    engines = getattr(SqlAlchemyStore, "_engine_map", {})
    for uri in [u for u in list(engines) if tracking_path(u) == db]:
        engines.pop(uri).dispose()


def tracking_path(uri: str) -> Path | None:
    """The file of a ``sqlite:///`` URI (query dropped), else None."""
    return Path(uri[len("sqlite:///"):].split("?", 1)[0]) if uri.startswith("sqlite:///") else None


def create(db: Path) -> None:
    """Create a store with MLflow's full schema at `db` (absent, or to be replaced): in a temporary file beside
    it, renamed into place once complete."""
    _forget_engines(db)
    for stale in db.parent.glob(f".{db.name}{TMP_MARK}*"):  # left by a creation that was killed
        with contextlib.suppress(OSError):
            stale.unlink()
    tmp = db.parent / f".{db.name}{TMP_MARK}{os.getpid()}-{secrets.token_hex(4)}"
    try:
        from mlflow.store.db.utils import _initialize_tables, create_sqlalchemy_engine

        engine = create_sqlalchemy_engine(f"sqlite:///{tmp}")
        try:
            _initialize_tables(engine)
        finally:
            engine.dispose()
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


def _state(db: Path) -> dict:
    """What sqlite3 says of `db`: quick_check's verdict, tables, alembic revision, number of runs.

    Read-write: a process killed mid-transaction leaves a hot journal, which only a writer can roll back."""
    con = sqlite3.connect(str(db), timeout=30)
    try:
        verdict = [row[0] for row in con.execute("PRAGMA quick_check(5)").fetchall()]
        tables = {row[0] for row in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        revision = None
        if "alembic_version" in tables:
            row = con.execute("SELECT version_num FROM alembic_version").fetchone()
            revision = row[0] if row else None
        runs = con.execute("SELECT count(*) FROM runs").fetchone()[0] if "runs" in tables else 0
    finally:
        con.close()
    return {"ok": verdict == ["ok"], "verdict": "; ".join(verdict), "tables": tables, "revision": revision,
            "runs": runs}


def check(db: Path) -> None:
    """Make `db` a usable store of the installed MLflow, or raise StoreError (see the module doc).

    An absent or empty file is created (:func:`create`); a half-created store without runs is rebuilt."""
    if not db.exists() or db.stat().st_size == 0:
        create(db)
        return
    try:
        state = _state(db)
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
        for path in (db, Path(f"{db}-journal"), Path(f"{db}-wal"), Path(f"{db}-shm")):
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
        create(db)
        return
    if half:
        what = f"leftover tables {', '.join(leftovers)}" if leftovers else "no alembic revision"
        raise StoreError(f"{db} was left half-created or half-migrated ({what}) and holds {state['runs']} runs; "
                         f"back it up, then try 'mlflow db upgrade sqlite:///{db}', or move it aside "
                         f"(mv {db} {db}.broken) and start a new store")
    raise StoreError(f"{db} has MLflow schema revision {state['revision']}, but the installed MLflow "
                     f"{_mlflow_version()} expects {head}: an older store is upgraded with 'mlflow db upgrade "
                     f"sqlite:///{db}' (after a backup); a newer one needs the MLflow that wrote it, or use "
                     "another store (tracking.uri=...)")
