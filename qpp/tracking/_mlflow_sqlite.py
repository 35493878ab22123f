"""MLflow's SQLite stores below MLflow: the schema (its revision, its tables, its creation) and what sqlite3
reads of a store file before MLflow opens it. With `qpp.tracking._mlflow`, the only module that relies on
MLflow's internals or runs SQL on MLflow's tables (tests/test_mlflow_internals.py):

=====================================================  ============================  ===============================
internal                                               what for                      fallback when it moved
=====================================================  ============================  ===============================
sqlite3 on ``experiments``, ``experiment_tags``        `checked_experiment` (no      None: ``ensure_experiment``
                                                       MLflow import, ~ms)
sqlite3 on ``sqlite_master``, ``alembic_version``,     `inspect`: what a file holds  none: needed before MLflow
``runs``, ``experiments``                              (read-only)                   opens (and changes) a file
sqlite3 on ``runs``, ``tags``, ``latest_metrics``      `key_runs`, `latest_metrics`:     the client's ``search_runs``
                                                       a resumed sweep's skips
``mlflow/store/db_migrations/versions/*.py``,          `head_revision`               MLflow's own function
``mlflow.store.db.utils._get_latest_schema_revision``
``mlflow.store.db.utils.create_sqlalchemy_engine``,    `create_schema` in a given    ``MlflowClient(...)`` on the
``_initialize_tables``                                 file                          file (creates it too)
a fresh store's tables and columns                     `expected_tables`             none: read from a new schema
``SqlAlchemyStore._engine_map``                        `forget_engines`              nothing cached to forget
=====================================================  ============================  ===============================
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import json
import os
import re
import sqlite3
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

SQLITE_PREFIX = "sqlite:///"

MARKER_TABLE = "qpp_creating_store"
"""The table qpp writes first into a store it creates and drops last, before the store takes its name: a file
holding it is a store qpp began and never finished (`inspect`'s ``marker``)."""

CACHE_VAR = "QPP_CACHE_DIR"
"""Environment variable: the folder of qpp's per-user cache (default ``$XDG_CACHE_HOME/qpp``, ``~/.cache/qpp``)."""


# --------------------------------------------------------------------------------------------------
# What a store file holds, read-only


@dataclass
class FileState:
    """What sqlite3 reads of a database file without writing to it (`inspect`)."""

    tables: dict[str, frozenset[str]] = field(default_factory=dict)
    """Every table and its columns."""
    objects: int = 0
    """Schema objects of any kind (tables, indexes, views, triggers)."""
    header_set: bool = False
    """``user_version`` or ``application_id`` is set: another program marked the file as its own."""
    revision: str | None = None
    """Alembic's revision (``alembic_version``), None without one."""
    runs: int = 0
    experiments: int = 0
    verdict: str | None = None
    """``PRAGMA quick_check``'s lines joined ("ok" when sound), or the error of a table that could not be
    read; None when not asked and all was read."""
    hot_journal: bool = False
    """A killed writer left a journal to roll back (read as the file is, without it)."""

    @property
    def ok(self) -> bool:
        return self.verdict in (None, "ok")

    @property
    def marker(self) -> bool:
        """The file is a store qpp began creating and never finished (`MARKER_TABLE`)."""
        return MARKER_TABLE in self.tables

    @property
    def mlflow(self) -> bool:
        """The file has MLflow's tables (alembic's revision table, or MLflow's experiments and runs)."""
        return "alembic_version" in self.tables or {"experiments", "runs"} <= set(self.tables)

    @property
    def blank(self) -> bool:
        """A database without any schema object or mark of another program: it holds nothing."""
        return self.objects == 0 and not self.header_set


def _read(con: sqlite3.Connection, state: FileState, quick_check: bool) -> None:
    if quick_check:
        state.verdict = "; ".join(row[0] for row in con.execute("PRAGMA quick_check(5)").fetchall())
    names = [row[0] for row in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
    state.objects = con.execute("SELECT count(*) FROM sqlite_master").fetchone()[0]
    state.header_set = any(con.execute(f"PRAGMA {p}").fetchone()[0] for p in ("user_version", "application_id"))
    state.tables = {n: frozenset(r[1] for r in con.execute(f"PRAGMA table_info('{n}')")) for n in names}
    try:
        if "alembic_version" in state.tables:
            row = con.execute("SELECT version_num FROM alembic_version").fetchone()
            state.revision = row[0] if row else None
        for table in ("runs", "experiments"):
            if table in state.tables:
                setattr(state, table, con.execute(f"SELECT count(*) FROM {table}").fetchone()[0])
    except sqlite3.DatabaseError as e:  # a damaged page: what quick_check would find
        if getattr(e, "sqlite_errorname", "") in ("SQLITE_BUSY", "SQLITE_LOCKED"):
            raise
        state.verdict = state.verdict if state.verdict not in (None, "ok") else str(e)


def inspect(db: Path, quick_check: bool = False) -> FileState:
    """What the SQLite file `db` holds (`FileState`), read without writing to it: a journal a killed writer
    left is not rolled back (only a writer can), the file is then read as it is (``hot_journal``).
    sqlite3.DatabaseError propagates: not a database, locked, unreadable."""
    state = FileState()
    for mode in ("mode=ro", "immutable=1"):
        con = sqlite3.connect(f"{db.as_uri()}?{mode}", uri=True, timeout=30)
        try:
            _read(con, state, quick_check and mode == "mode=ro")
            return state
        except sqlite3.OperationalError as e:
            if getattr(e, "sqlite_errorname", "") != "SQLITE_READONLY_ROLLBACK" or mode != "mode=ro":
                raise
            state.hot_journal = True
        finally:
            con.close()
    return state  # pragma: no cover - the loop returns or raises


def roll_back(db: Path) -> None:
    """Open the MLflow store `db` for writing once: SQLite rolls back the journal a killed writer left."""
    con = sqlite3.connect(str(db), timeout=30)
    try:
        con.execute("SELECT count(*) FROM sqlite_master").fetchone()
    finally:
        con.close()


def _write(path: Path, *statements: tuple[str, tuple]) -> None:
    """Run `statements` ((sql, parameters) each) on the SQLite file `path` in one transaction."""
    con = sqlite3.connect(str(path))
    try:
        for sql, parameters in statements:
            con.execute(sql, parameters)
        con.commit()
    finally:
        con.close()


def mark(path: Path) -> None:
    """Write `MARKER_TABLE` into the new database file `path` (qpp's creation has begun)."""
    _write(path, (f"CREATE TABLE {MARKER_TABLE} (pid INTEGER)", ()),
           (f"INSERT INTO {MARKER_TABLE} VALUES (?)", (os.getpid(),)))


def unmark(path: Path) -> None:
    """Drop `MARKER_TABLE` from `path` (qpp's creation is complete)."""
    _write(path, (f"DROP TABLE {MARKER_TABLE}", ()))


def checked_experiment(db: Path, name: str, tag: str, value: str) -> tuple[str, str] | None:
    """(id, artifact location) of the active experiment `name` of SQLite store `db` whose experiment tag `tag`
    is `value`, read read-only with sqlite3 (no MLflow import); None when there is none. sqlite3.Error
    propagates (a locked or foreign database)."""
    con = sqlite3.connect(f"{db.as_uri()}?mode=ro", uri=True, timeout=5)
    try:
        row = con.execute(
            "SELECT e.experiment_id, e.artifact_location FROM experiments e JOIN experiment_tags t "
            "ON t.experiment_id = e.experiment_id WHERE e.name = ? AND e.lifecycle_stage = 'active' "
            "AND t.key = ? AND t.value = ?", (name, tag, value)).fetchone()
    finally:
        con.close()
    return (str(row[0]), str(row[1])) if row else None


def key_runs(db: Path, experiment_id: str, key_tag: str) -> list[tuple[str, str, int, tuple[str, str]]]:
    """(run key, status, start time, (run id, run name)) of every FINISHED or RUNNING active run of experiment
    `experiment_id` in SQLite store `db` that has tag `key_tag`, read read-only with sqlite3 (no MLflow import).
    sqlite3.Error propagates (a locked or foreign database)."""
    con = sqlite3.connect(f"{db.as_uri()}?mode=ro", uri=True, timeout=5)
    try:
        rows = con.execute(
            "SELECT t.value, r.status, r.start_time, r.run_uuid, r.name FROM runs r JOIN tags t "
            "ON t.run_uuid = r.run_uuid WHERE r.experiment_id = ? AND r.lifecycle_stage = 'active' AND t.key = ? "
            "AND r.status IN ('FINISHED', 'RUNNING')", (int(experiment_id), key_tag)).fetchall()
    finally:
        con.close()
    return [(key, status, start or 0, (str(run_id), str(name or ""))) for key, status, start, run_id, name in rows]


def latest_metrics(db: Path, run_ids: list[str]) -> dict[str, dict[str, float]]:
    """{run id: {metric: its latest value}} of the runs `run_ids` of SQLite store `db` (``latest_metrics``: what
    MLflow's ``run.data.metrics`` holds), read read-only with sqlite3. sqlite3.Error propagates."""
    metrics: dict[str, dict[str, float]] = {}
    con = sqlite3.connect(f"{db.as_uri()}?mode=ro", uri=True, timeout=5)
    try:
        for i in range(0, len(run_ids), 500):  # SQLite's bound on a statement's parameters
            chunk = run_ids[i: i + 500]
            for run_id, key, value, is_nan in con.execute(
                    "SELECT run_uuid, key, value, is_nan FROM latest_metrics WHERE run_uuid IN "
                    f"({', '.join('?' * len(chunk))})", chunk):
                metrics.setdefault(run_id, {})[key] = float("nan") if is_nan else float(value)
    finally:
        con.close()
    return metrics


# --------------------------------------------------------------------------------------------------
# Schema: its version, its tables, its creation, MLflow's engine cache


def migrations_folder() -> Path:
    """MLflow's alembic migration scripts (found without importing MLflow)."""
    spec = importlib.util.find_spec("mlflow")
    root = Path(next(iter(spec.submodule_search_locations or []), "")) if spec is not None else Path()
    return root / "store" / "db_migrations" / "versions"


@functools.lru_cache(maxsize=1)
def head_revision() -> str:
    """The alembic revision of the schema the installed MLflow creates and expects.

    Read from MLflow's migration scripts (``revision`` and ``down_revision`` of each) without importing MLflow
    (~1.6 s, which a sweep's launching process avoids); MLflow's own function when that fails."""
    revisions, parents = set(), set()
    for path in migrations_folder().glob("*.py"):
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


def _schema_functions() -> tuple[Any, Any] | None:
    """MLflow's (create_sqlalchemy_engine, _initialize_tables), or None where they moved."""
    try:
        from mlflow.store.db.utils import _initialize_tables, create_sqlalchemy_engine
    except ImportError:
        return None
    return create_sqlalchemy_engine, _initialize_tables


def create_schema(path: Path) -> None:
    """MLflow's full schema in the SQLite file `path` (new, or holding only `MARKER_TABLE`; no engine of it
    left cached)."""
    found = _schema_functions()
    if found is None:  # moved: MLflow's client creates the schema of a new file itself
        from mlflow import MlflowClient

        MlflowClient(tracking_uri=SQLITE_PREFIX + str(path)).search_experiments(max_results=1)
        forget_engines(path)
        return
    create_engine, initialize = found
    engine = create_engine(SQLITE_PREFIX + str(path))
    try:
        initialize(engine)
    finally:
        engine.dispose()


def _cache_file() -> Path:
    from importlib.metadata import version

    root = os.environ.get(CACHE_VAR) or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "qpp"
    return Path(root) / f"mlflow-{version('mlflow')}-{head_revision()}-tables.json"


def remember_tables(db: Path) -> None:
    """Keep the tables and columns of `db`, a store just created by the installed MLflow, as `expected_tables`
    (in qpp's cache folder; nothing is kept where it cannot be written)."""
    path = _cache_file()
    if path.is_file():
        return
    tables = {n: sorted(c) for n, c in inspect(db).tables.items() if n != MARKER_TABLE}
    with contextlib.suppress(OSError):
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.name, dir=path.parent)
        with os.fdopen(fd, "w") as fh:
            json.dump(tables, fh)
        os.replace(tmp, path)
    expected_tables.cache_clear()


@functools.lru_cache(maxsize=1)
def expected_tables() -> dict[str, frozenset[str]]:
    """Every table (and its columns) of a store the installed MLflow creates: read from qpp's cache folder
    (`remember_tables`, ~ms), else from a schema created in a temporary folder (~2 s, once per MLflow version)."""
    with contextlib.suppress(OSError, ValueError):
        return {k: frozenset(v) for k, v in json.loads(_cache_file().read_text()).items()}
    with tempfile.TemporaryDirectory(prefix="qpp-schema-") as tmp:
        db = Path(tmp) / "fresh.db"
        create_schema(db)
        remember_tables(db)
        return {n: c for n, c in inspect(db).tables.items()}


def missing_tables(state: FileState) -> list[str]:
    """The tables (``table`` or ``table.column``) of the installed MLflow's schema that `state` lacks."""
    out = []
    for table, columns in sorted(expected_tables().items()):
        have = state.tables.get(table)
        if have is None:
            out.append(table)
        else:
            out.extend(f"{table}.{c}" for c in sorted(columns - have))
    return out


def forget_engines(db: Path) -> None:
    """Dispose of MLflow's cached SQLAlchemy engines on `db` (their pooled connections would go on reading and
    writing a replaced file)."""
    if "mlflow.store.tracking.sqlalchemy_store" not in sys.modules:
        return
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    engines = getattr(SqlAlchemyStore, "_engine_map", {})
    for uri in [u for u in list(engines) if _sqlite_file(u) == db]:
        engines.pop(uri).dispose()


def _sqlite_file(uri: str) -> Path | None:
    """The file of a ``sqlite:///`` URI (query dropped), else None."""
    return Path(uri[len(SQLITE_PREFIX):].split("?", 1)[0]) if uri.startswith(SQLITE_PREFIX) else None
