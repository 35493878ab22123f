"""MLflow tracking for qpp runs: where the store is, the experiment, the run key, and batched logging.

The embedded default store is SQLite at the project root (``sqlite:///<root>/mlflow.db``, an absolute
URI) with artifacts in ``<root>/mlartifacts``; ``tracking.uri=http://host:port`` points at an MLflow server
instead. Every function here takes the URI explicitly and works through an :class:`mlflow.MlflowClient`:
no global MLflow state (``mlflow.set_tracking_uri``, ``set_experiment``, active runs) is used, so runs in
one process never leak into each other.

Known MLflow 3 pitfalls handled here:

* a new SQLite database raced by parallel processes crashes on schema creation, and two processes
  creating the same experiment race too: :func:`ensure_experiment` creates schema and experiment under a
  file lock (SQLite) or retries on "already exists" (server), and returns the id that runs then name;
* ``log_metric`` costs ~7 ms a call and ``log_batch`` ~70 us a value on SQLite: a run's series go into a
  SQL store as one bulk insert, elsewhere through ``log_batch`` in chunks of 1000 (:func:`log_series`);
* telemetry is disabled and SQLAlchemy 2.1's deprecation warning on every store start is filtered
  (:func:`configure_environment`).

MLflow itself is imported lazily, inside the functions that need it, so that validating a config or
computing a run key stays fast.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import logging
import math
import os
import re
import subprocess
import time
import warnings
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

from qpp.errors import QppError, one_line

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

__all__ = [
    "RUN_KEY_EXCLUDED",
    "TrackingError",
    "artifact_location_for",
    "check_server",
    "check_store",
    "client",
    "configure_environment",
    "default_store_uri",
    "ensure_experiment",
    "experiment_name",
    "find_runs",
    "flatten_params",
    "git_commit",
    "is_server",
    "known_experiment",
    "log_metrics",
    "log_params",
    "log_rows",
    "log_series",
    "metric_rows",
    "mark_stale_running",
    "project_root",
    "resolve_uri",
    "retry_busy",
    "run_key",
    "scrub",
    "series_rows",
    "sqlite_path",
    "take_credentials",
]

RUN_KEY_EXCLUDED = ("tracking", "hydra", "rerun")
"""Top-level config keys left out of the run key: where a run is logged, never what it computes."""

PARAM_MAX_CHARS = 500
"""Param values longer than this, or spanning lines (map layouts), are logged as 'sha256:<16 hex>'.

MLflow's own limit is 6000 characters; the full value is always in the run's config.yaml artifact.
"""

SERVER_CHECK_TIMEOUT = 3.0
"""Seconds to wait for a tracking server's /health before giving up with a TrackingError."""

log = logging.getLogger(__name__)


class TrackingError(QppError, RuntimeError):
    """The tracking store cannot be used (unreachable server, unsupported URI): one line, a user's error."""

    def __init__(self, message: str):
        super().__init__(scrub(one_line(message)))


# --------------------------------------------------------------------------------------------------
# Environment


_CONFIGURED = False


def configure_environment() -> None:
    """Environment variables, warning filters and logger levels for quiet, bounded MLflow calls.

    Idempotent. Environment variables are only defaults (``setdefault``): a user's own value wins.
    """
    global _CONFIGURED
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    # a reachable server that hangs must not block a sweep forever; a dead one is caught by check_server
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_TIMEOUT", "30")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "2")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR", "1")
    os.environ.setdefault("MLFLOW_SUPPRESS_PRINTING_URL_TO_STDOUT", "true")  # one "View run" line per run
    if _CONFIGURED:
        return
    _CONFIGURED = True
    warnings.filterwarnings("ignore", message=r".*``noload`` loader strategy is deprecated.*")
    warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"sqlalchemy\..*")
    warnings.filterwarnings("ignore", category=FutureWarning, module=r"mlflow\..*")
    for name in ("alembic", "mlflow.store.db.utils", "mlflow.store.tracking.sqlalchemy_store"):
        logging.getLogger(name).setLevel(logging.WARNING)


# --------------------------------------------------------------------------------------------------
# Where the store is


def project_root() -> Path:
    """The project root: the folder holding ``conf/`` (the parent of the ``pipelines`` package)."""
    import importlib.util

    try:
        spec = importlib.util.find_spec("pipelines")
    except (ImportError, ValueError):  # pragma: no cover - qpp used without the pipelines package
        spec = None
    for location in list(spec.submodule_search_locations or []) if spec is not None else []:
        root = Path(location).resolve().parent
        if (root / "conf").is_dir():
            return root
    return Path(__file__).resolve().parents[2]


def default_store_uri() -> str:
    """``sqlite:///<project root>/mlflow.db`` (absolute)."""
    return "sqlite:///" + str(project_root() / "mlflow.db")


def is_server(uri: str) -> bool:
    """True for an http(s) tracking server URI."""
    return urlparse(uri).scheme in ("http", "https")


def sqlite_path(uri: str) -> Path | None:
    """The database file of a ``sqlite:///`` URI, else None."""
    if not uri.startswith("sqlite:"):
        return None
    rest = uri[len("sqlite:"):]
    if not rest.startswith("///"):
        raise TrackingError(f"tracking.uri={uri}: an SQLite URI is sqlite:///PATH (three slashes, then the path)")
    path = rest[3:].split("?", 1)[0]
    if path in ("", ":memory:"):
        raise TrackingError(f"tracking.uri={uri}: an in-memory store would lose every run; give a file")
    return Path(path)


def resolve_uri(uri: str | None) -> str:
    """The absolute tracking URI for ``tracking.uri`` (None: the embedded default store).

    A relative SQLite path, or a bare ``*.db``/``*.sqlite`` path, is made absolute against the current
    directory (so that every job, whatever its working directory, writes to the same file). MLflow's file
    store (a directory, ``file:``) is refused: MLflow 3 deprecates it and this project does not use it.
    """
    if uri is None or str(uri).strip() == "":
        return default_store_uri()
    uri = str(uri).strip()
    scheme = urlparse(uri).scheme
    if scheme in ("http", "https"):
        return uri.rstrip("/")
    if scheme == "sqlite":
        path = sqlite_path(uri)
        assert path is not None
        query = uri.split("?", 1)[1] if "?" in uri else ""
        return "sqlite:///" + str(path.expanduser().absolute()) + (f"?{query}" if query else "")
    if scheme in ("", "file") and Path(uri.removeprefix("file://")).suffix in (".db", ".sqlite", ".sqlite3"):
        return "sqlite:///" + str(Path(uri.removeprefix("file://")).expanduser().absolute())
    if scheme in ("", "file"):
        raise TrackingError(
            f"tracking.uri={uri}: MLflow's file store is not supported; "
            "use sqlite:///PATH.db (or a PATH.db) or http://HOST:PORT"
        )
    return uri  # postgresql://, mysql://, databricks ...: passed through as is


def artifact_location_for(uri: str, experiment: str, artifacts: str | None = None) -> str | None:
    """Artifact location of a new experiment: ``<artifacts root>/<experiment>`` as a file URI.

    The artifacts root is ``tracking.artifacts`` if given, else ``mlartifacts/`` beside the SQLite file
    (``<project root>/mlartifacts`` for the default store). On a server: None (the server decides),
    unless ``tracking.artifacts`` is given.
    """
    db = sqlite_path(uri)
    if artifacts:
        if "://" in str(artifacts):
            return f"{str(artifacts).rstrip('/')}/{_safe_name(experiment)}"
        root = Path(artifacts).expanduser().absolute()
    elif db is not None:
        root = db.parent / "mlartifacts"
    else:
        return None
    return (root / _safe_name(experiment)).as_uri()


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "experiment"


def check_server(uri: str, timeout: float = SERVER_CHECK_TIMEOUT) -> None:
    """TrackingError within `timeout` seconds unless the server at `uri` answers ``GET /health``."""
    import requests

    try:
        response = requests.get(f"{uri.rstrip('/')}/health", timeout=timeout, auth=_server_auth())
    except requests.RequestException as e:
        reason = type(e).__name__
        if isinstance(e, requests.ConnectionError):
            reason = "connection refused or host unreachable"
        elif isinstance(e, requests.Timeout):
            reason = f"no answer within {timeout:g} s"
        raise TrackingError(f"cannot reach the MLflow tracking server at {scrub(uri)} ({reason}); "
                            "start it (mlflow server ...) or fix tracking.uri") from None
    if response.status_code != 200:
        raise TrackingError(f"MLflow tracking server at {scrub(uri)} answered /health with HTTP "
                            f"{response.status_code}")


# --------------------------------------------------------------------------------------------------
# Credentials


_USERINFO = re.compile(r"(?P<scheme>\b[A-Za-z][A-Za-z0-9+.-]*://)[^/\s@'\"`]+@")


def scrub(text: str) -> str:
    """`text` with the user info (``user:password@``) of every URI in it removed."""
    return _USERINFO.sub(lambda m: m.group("scheme"), text)


def take_credentials(args: Iterable[str]) -> list[str]:
    """Command-line `args` with the user info of a ``tracking.uri=http(s)://user:password@host`` removed; the
    credentials go into ``MLFLOW_TRACKING_USERNAME`` and ``MLFLOW_TRACKING_PASSWORD`` instead (what MLflow's
    client and :func:`check_server` authenticate with), so that neither Hydra's files, the config, the params
    nor a command line written anywhere ever holds the password."""
    from urllib.parse import unquote

    out = []
    for arg in args:
        key, sep, value = arg.partition("=")
        parsed = urlparse(value) if sep and key.lstrip("+~") == "tracking.uri" else None
        if parsed is not None and parsed.scheme in ("http", "https") and "@" in parsed.netloc:
            if parsed.username is not None:
                os.environ["MLFLOW_TRACKING_USERNAME"] = unquote(parsed.username)
            if parsed.password is not None:
                os.environ["MLFLOW_TRACKING_PASSWORD"] = unquote(parsed.password)
            arg = f"{key}={scrub(value)}"
        out.append(arg)
    return out


def _server_auth() -> tuple[str, str] | None:
    user = os.environ.get("MLFLOW_TRACKING_USERNAME")
    return (user, os.environ.get("MLFLOW_TRACKING_PASSWORD", "")) if user else None


# --------------------------------------------------------------------------------------------------
# Experiments


def experiment_name(cfg: Any) -> str:
    """``tracking.experiment``, else the experiment config's ``name``, else ``default``."""
    tracking = _get(cfg, "tracking")
    name = _get(tracking, "experiment")
    if name:
        return str(name)
    experiment = _get(cfg, "experiment")
    name = _get(experiment, "name") if isinstance(experiment, Mapping) or hasattr(experiment, "get") else None
    return str(name) if name else "default"


@functools.lru_cache(maxsize=8)
def client(uri: str):
    """A cached MlflowClient for `uri` (creating it on a new SQLite file creates the schema)."""
    configure_environment()
    from mlflow import MlflowClient

    if uri.startswith("sqlite:///") and "?" not in uri:
        uri += f"?timeout={SQLITE_TIMEOUT:g}"  # SQLite's own wait for a lock, before MLflow's busy_timeout is set
    return MlflowClient(tracking_uri=uri)


SQLITE_TIMEOUT = 60.0
"""Seconds an SQLite connection of the client waits for a lock another process holds (SQLite's default: 5)."""


@contextlib.contextmanager
def _file_lock(path: Path) -> Iterator[None]:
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


def ensure_experiment(uri: str, name: str, artifact_location: str | None = None) -> str:
    """Create (once) the store's schema and the experiment `name`; return its id.

    Safe to call from parallel processes: on SQLite, schema and experiment are created under a file lock
    beside the database (``<db>-lock``); on a server, a concurrent "already exists" is read back. A
    deleted experiment of that name is an error (MLflow would refuse to log into it).
    `artifact_location` None means :func:`artifact_location_for` (``mlartifacts/<name>`` beside SQLite).
    A store that cannot be written (a read-only or full folder) is a one-line TrackingError naming it, and a
    database file this call created but could not fill with the schema is removed again.
    """
    configure_environment()
    uri = resolve_uri(uri)
    if is_server(uri):
        check_server(uri)
    if artifact_location is None:
        artifact_location = artifact_location_for(uri, name)
    db = sqlite_path(uri)
    lock = _file_lock(Path(str(db) + "-lock")) if db is not None else contextlib.nullcontext()
    if db is not None:
        _check_store_folder(uri, db)
    from mlflow.exceptions import MlflowException
    from sqlalchemy.exc import SQLAlchemyError

    try:
        with lock:
            new_db = db is not None and not db.exists()
            try:
                if db is not None:
                    _check_sqlite(db)
                c = client(uri)
                exp = c.get_experiment_by_name(name)
                if exp is None:
                    try:
                        tags = {CHECKED_TAG: _mlflow_version()} if db is not None else None
                        return c.create_experiment(name, artifact_location=artifact_location, tags=tags)
                    except MlflowException as e:
                        if e.error_code != "RESOURCE_ALREADY_EXISTS":
                            raise
                        exp = c.get_experiment_by_name(name)
                        if exp is None:
                            raise
            except (MlflowException, SQLAlchemyError) as e:
                if new_db:
                    _remove_database(db)
                raise TrackingError(f"tracking store {uri}: {_store_message(e)}") from None
    except OSError as e:  # the lock file beside the database: a read-only or full folder
        raise TrackingError(f"tracking.uri={uri}: cannot write {e.filename or db}: {e.strerror or e}") from None
    if exp.lifecycle_stage != "active":
        raise TrackingError(
            f"MLflow experiment '{name}' is deleted; restore it (mlflow experiments restore "
            f"--experiment-id {exp.experiment_id}) or choose another name with tracking.experiment=NAME"
        )
    if db is not None:
        warn_foreign_artifacts(uri, name, exp.artifact_location)
    if db is not None and exp.tags.get(CHECKED_TAG) != _mlflow_version():
        with contextlib.suppress(MlflowException, SQLAlchemyError):  # only a shortcut for the next sweep is lost
            c.set_experiment_tag(exp.experiment_id, CHECKED_TAG, _mlflow_version())
    return exp.experiment_id


_CHECKED_STORES: set[str] = set()
"""SQLite stores this process has checked (`qpp.store.check`): once a process, under the creation lock."""

BUSY_RETRIES = (0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
"""Back-off (seconds) between the tries of an SQLite store that another process holds locked (busy)."""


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
            log.warning("tracking store busy (%s); trying again in %g s", _store_message(e), pause)
            time.sleep(pause)


def _check_sqlite(db: Path) -> None:
    """`qpp.store.check` once per process and store (the caller holds the store's lock); TrackingError."""
    from qpp import store

    if str(db) in _CHECKED_STORES:
        return
    try:
        retry_busy(store.check, db)
    except store.StoreError as e:
        raise TrackingError(f"tracking store: {e}") from None
    client.cache_clear()  # a client made before a rebuild must not be reused
    _CHECKED_STORES.add(str(db))


def _check_store_folder(uri: str, db: Path) -> None:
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
    and create a missing one whole (`qpp.store`); once per process. A no-op for servers."""
    db = sqlite_path(resolve_uri(uri))
    if db is None or str(db) in _CHECKED_STORES:
        return
    _check_store_folder(uri, db)
    try:
        with _file_lock(Path(str(db) + "-lock")):
            _check_sqlite(db)
    except OSError as e:
        raise TrackingError(f"tracking.uri={uri}: cannot write {e.filename or db}: {e.strerror or e}") from None


def foreign_artifacts(uri: str, name: str, location: str | None) -> str | None:
    """A warning when experiment `name` of SQLite store `uri` keeps its artifacts in the default folder of
    another store's place (``<X>/mlartifacts/<name>`` with X not the store's folder): a store copied or moved
    from X, whose new runs would write into X. None otherwise."""
    db = sqlite_path(uri)
    if db is None or not location or not location.startswith("file://"):
        return None
    from urllib.parse import unquote

    folder = Path(unquote(urlparse(location).path))
    if folder.parent.name != "mlartifacts" or folder.parent.parent == db.parent.absolute():
        return None
    return (f"experiment '{name}' of the store {db} keeps its artifacts in {folder}, outside the store's folder "
            f"(a copied or moved store?): its new runs write there; give tracking.experiment=NEW_NAME for "
            f"artifacts beside this store")


_WARNED: set[tuple[str, str]] = set()


def warn_foreign_artifacts(uri: str, name: str, location: str | None) -> None:
    """`foreign_artifacts` as a logged warning, once per process, store and experiment."""
    message = foreign_artifacts(uri, name, location)
    if message and (uri, name) not in _WARNED:
        _WARNED.add((uri, name))
        log.warning(message)


CHECKED_TAG = "qpp.checked_with_mlflow"
"""Experiment tag: the MLflow version whose store (schema verified) last opened the experiment in
`ensure_experiment`; what lets :func:`known_experiment` trust a SQLite store without importing MLflow."""


def _mlflow_version() -> str:
    from importlib.metadata import version

    return version("mlflow")


def known_experiment(uri: str, name: str) -> tuple[str, str] | None:
    """(id, artifact location) of the active experiment `name` in an existing SQLite store, read with
    sqlite3 in a few milliseconds instead of MLflow's ~1.6 s of imports and schema checks; None unless
    `ensure_experiment` has opened it with the installed MLflow (its `CHECKED_TAG`), or on any doubt (no
    such file, a read-only one, a locked or foreign database). A sweep's launching process uses it before
    its workers start.
    """
    import sqlite3
    from importlib.metadata import PackageNotFoundError

    db = sqlite_path(resolve_uri(uri))
    if db is None or not db.is_file() or not (os.access(db, os.W_OK) and os.access(db.parent, os.W_OK)):
        return None  # ensure_experiment names what is wrong
    try:
        con = sqlite3.connect(f"{db.as_uri()}?mode=ro", uri=True, timeout=5)
        try:
            row = con.execute(
                "SELECT e.experiment_id, e.artifact_location FROM experiments e JOIN experiment_tags t "
                "ON t.experiment_id = e.experiment_id WHERE e.name = ? AND e.lifecycle_stage = 'active' "
                "AND t.key = ? AND t.value = ?", (name, CHECKED_TAG, _mlflow_version())).fetchone()
        finally:
            con.close()
    except (sqlite3.Error, PackageNotFoundError):
        return None
    return (str(row[0]), str(row[1])) if row else None


def _store_message(e: BaseException) -> str:
    """The first line of a store error (SQLAlchemy's own text ends in the SQL statement and a link)."""
    inner = getattr(e, "orig", None)  # sqlalchemy: the DB-API error, e.g. "database or disk is full"
    text = str(inner) if inner is not None else str(getattr(e, "message", e))
    return " ".join(text.strip().splitlines()[0].split()) if text.strip() else type(e).__name__


def _remove_database(db: Path) -> None:
    """Remove a database file (and its journals) that this process created and could not finish."""
    client.cache_clear()  # a client on the removed file must not be reused
    for path in (db, Path(f"{db}-journal"), Path(f"{db}-wal"), Path(f"{db}-shm")):
        with contextlib.suppress(OSError):
            path.unlink()


# --------------------------------------------------------------------------------------------------
# Params, run key, git


def _get(node: Any, key: str, default: Any = None) -> Any:
    if node is None:
        return default
    getter = getattr(node, "get", None)
    value = getter(key, default) if getter is not None else getattr(node, key, default)
    return default if value is None else value


def _plain(cfg: Any) -> Any:
    """A resolved plain-Python copy of a config (DictConfig, dataclass or mapping)."""
    from omegaconf import DictConfig, ListConfig, OmegaConf

    if isinstance(cfg, (DictConfig, ListConfig)):
        return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=False)
    if hasattr(cfg, "__dataclass_fields__"):
        return OmegaConf.to_container(OmegaConf.structured(cfg), resolve=True)
    return cfg


def run_key(cfg: Any) -> str:
    """sha256 (hex) of the resolved config without the keys in RUN_KEY_EXCLUDED.

    Two runs with the same key compute the same thing (same variant, map, seed, schedules, experiment).
    The config is serialised as canonical JSON (sorted keys, no spaces). Maps count by their contents, not
    their files' paths (`qpp.maps.content_keyed`).
    """
    from qpp.maps import content_keyed

    plain = _plain(cfg)
    kept = content_keyed({k: v for k, v in plain.items() if k not in RUN_KEY_EXCLUDED})
    text = json.dumps(kept, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _param_value(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        text = json.dumps(value, default=str)
    else:
        text = str(value)
    if "\n" in text or len(text) > PARAM_MAX_CHARS:
        return "sha256:" + hashlib.sha256(text.encode()).hexdigest()[:16]
    return scrub(text)


def flatten_params(cfg: Any) -> dict[str, str]:
    """The resolved config flattened to MLflow params: dotted keys, string values.

    None -> ``null``, booleans -> ``true``/``false`` (as typed on the command line), lists -> JSON;
    multi-line or long values (map layouts) -> ``sha256:<16 hex>`` of the text; user info of URIs removed
    (:func:`scrub`).
    """
    out: dict[str, str] = {}

    def walk(node: Any, prefix: str) -> None:
        if isinstance(node, Mapping):
            if not node and prefix:
                out[prefix] = "{}"
            for k, v in node.items():
                walk(v, f"{prefix}.{k}" if prefix else str(k))
        else:
            out[prefix] = _param_value(node)

    walk(_plain(cfg), "")
    return out


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    """HEAD's commit of the project checkout, with ``-dirty`` when tracked files changed; 'unknown' if none."""
    root = project_root()
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (head + "-dirty" if dirty else head) if head else "unknown"


# --------------------------------------------------------------------------------------------------
# Runs


def find_runs(c: Any, experiment_id: str, key: str, statuses: Iterable[str] = ("FINISHED",)) -> list:
    """Runs of the experiment with tag ``qpp.run_key`` = `key` and one of `statuses`, newest first."""
    statuses = set(statuses)
    if not re.fullmatch(r"[0-9a-f]{64}", key):
        raise ValueError(f"not a run key: {key!r}")
    found = c.search_runs(
        [experiment_id], filter_string=f"tags.`qpp.run_key` = '{key}'", max_results=1000,
        order_by=["attributes.start_time DESC"],
    )
    return [r for r in found if r.info.status in statuses]  # the filter grammar has no OR on status


def mark_stale_running(c: Any, experiment_id: str, key: str, reason: str) -> list[str]:
    """Mark RUNNING runs with this run key KILLED (left over by a killed sweep); return their ids.

    Call it only when starting that key again: a run of the same key still alive in another process
    (the same sweep launched twice at once) would be marked too.
    """
    ids = []
    for r in find_runs(c, experiment_id, key, ("RUNNING",)):
        c.set_tag(r.info.run_id, "qpp.error", reason)
        c.set_terminated(r.info.run_id, "KILLED")
        ids.append(r.info.run_id)
    return ids


def _chunks(items: list, size: int) -> Iterator[list]:
    for i in range(0, len(items), size):
        yield items[i: i + size]


def log_params(c: Any, run_id: str, params: Mapping[str, str], tags: Mapping[str, str] | None = None) -> None:
    """Params (and tags) in batches of 100, MLflow's limit per log_batch."""
    from mlflow.entities import Param, RunTag

    for chunk in _chunks([Param(k, str(v)[:6000]) for k, v in params.items()], 100):
        c.log_batch(run_id, params=chunk, synchronous=True)
    if tags:
        for chunk in _chunks([RunTag(k, str(v)[:8000]) for k, v in tags.items()], 100):
            c.log_batch(run_id, tags=chunk, synchronous=True)


def _finite(value: Any) -> bool:
    try:
        return value is not None and math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


def metric_rows(metrics: Mapping[str, Any], step: int = 0, ts: int | None = None) -> list[tuple[str, float, int, int]]:
    """(key, value, timestamp, step) rows of scalar metrics; None and NaN values are left out."""
    ts = int(time.time() * 1000) if ts is None else ts
    return [(k, float(v), ts, step) for k, v in metrics.items() if _finite(v)]


def series_rows(series: Mapping[str, Any], steps: Any, prefix: str = "",
                ts: int | None = None) -> list[tuple[str, float, int, int]]:
    """(key, value, timestamp, step) rows of per-episode series ``<prefix><name>``, step = `steps[i]`;
    NaN entries are skipped."""
    ts = int(time.time() * 1000) if ts is None else ts
    steps = [int(s) for s in steps]
    rows = []
    for name, values in series.items():
        key = prefix + name
        for step, value in zip(steps, values):
            value = float(value)
            if math.isfinite(value):
                rows.append((key, value, ts, step))
    return rows


def log_rows(c: Any, run_id: str, rows: list[tuple[str, float, int, int]]) -> int:
    """Log `metric_rows`/`series_rows` together (one bulk insert on a SQL store); returns the row count."""
    _log_metric_rows(c, run_id, rows)
    return len(rows)


def log_metrics(c: Any, run_id: str, metrics: Mapping[str, Any], step: int = 0) -> None:
    """Scalar metrics in one batch; None and NaN values are left out (never logged as 0 or NaN)."""
    _log_metric_rows(c, run_id, metric_rows(metrics, step))


def log_series(c: Any, run_id: str, series: Mapping[str, Any], steps: Any, prefix: str = "") -> int:
    """Per-episode series ``<prefix><name>`` with step = `steps[i]`; returns the number of values logged.

    NaN entries are skipped (for example greedy_path_length of an episode whose greedy path missed the
    goal). On a SQL store the values go in as one bulk insert (:func:`_bulk_insert_metrics`), elsewhere
    through ``log_batch`` in chunks of 1000.
    """
    return log_rows(c, run_id, series_rows(series, steps, prefix))


METRIC_KEY = re.compile(r"^[\w\-. /:]{1,250}$")
"""Metric names MLflow accepts (alphanumerics, ``_ - . / :`` and spaces, at most 250 characters), when
they are also plain paths (:func:`_plain_metric_key`)."""


def _plain_metric_key(key: str) -> bool:
    """A name MLflow's own check would let through: allowed characters, and a path that normalises to
    itself (no ``//``, ``./``, leading ``/`` or ``..``)."""
    import posixpath

    norm = posixpath.normpath(key)
    return bool(METRIC_KEY.match(key)) and norm == key and norm != "." and not norm.startswith(("..", "/"))


def _log_metric_rows(c: Any, run_id: str, rows: list[tuple[str, float, int, int]]) -> None:
    """Log (key, value, timestamp, step) rows: one bulk insert on a SQL store, else log_batch chunks."""
    if not rows:
        return
    store = _sql_store(c)
    if store is not None and _bulk_insert_metrics(store, run_id, rows):
        return
    from mlflow.entities import Metric

    for chunk in _chunks([Metric(*row) for row in rows], 1000):
        c.log_batch(run_id, metrics=chunk, synchronous=True)


def _sql_store(c: Any) -> Any:
    """The SQLAlchemy store behind client `c` (SQLite, or any database URI), or None (a server)."""
    try:
        from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

        store = c._tracking_client.store
    except (ImportError, AttributeError):  # an MLflow whose internals moved: log_batch still works
        return None
    return store if isinstance(store, SqlAlchemyStore) else None


def _bulk_insert_metrics(store: Any, run_id: str, rows: list[tuple[str, float, int, int]]) -> bool:
    """Insert finite metric rows into a SQL store in one transaction; False if this path cannot be taken.

    What ``log_batch`` does, without its per-value ORM objects (~70 us each, most of a run's logging
    cost on SQLite): the run must be active, then one executemany INSERT into ``metrics`` and MLflow's own
    ``_update_latest_metrics_if_necessary`` for the newest value of each key (``latest_metrics``, what
    ``search_runs`` returns). Returns False, having written nothing, when a value is already stored (the
    same key, step, timestamp and value: log_batch skips those) or MLflow's store internals have moved;
    the caller then falls back to log_batch. Other store errors (full disk, locked) propagate as
    MlflowException, as log_batch's would.
    """
    if not all(_plain_metric_key(key) for key in {k for k, *_ in rows}):
        return False  # log_batch raises MLflow's own error for it
    try:
        import sqlalchemy
        from mlflow.exceptions import MlflowException
        from mlflow.store.tracking.dbmodels.models import SqlMetric
    except ImportError:
        return False
    latest: dict[str, tuple[str, float, int, int]] = {}
    for row in rows:
        best = latest.get(row[0])
        if best is None or (row[3], row[2], row[1]) > (best[3], best[2], best[1]):
            latest[row[0]] = row
    values = [{"run_uuid": run_id, "key": k, "value": v, "timestamp": t, "step": s, "is_nan": False}
              for k, v, t, s in rows]
    try:
        with store.ManagedSessionMaker(read_only=False) as session:
            store._check_run_is_active(store._get_run(run_uuid=run_id, session=session))
            session.execute(sqlalchemy.insert(SqlMetric), values)
            store._update_latest_metrics_if_necessary(
                [SqlMetric(run_uuid=run_id, key=k, value=v, timestamp=t, step=s, is_nan=False)
                 for k, v, t, s in latest.values()], session)
    except MlflowException as e:
        if isinstance(e.__cause__, (sqlalchemy.exc.IntegrityError, AttributeError, TypeError)):
            return False  # rolled back by the session maker
        raise
    except (AttributeError, TypeError):
        return False
    return True
