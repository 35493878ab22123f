"""MLflow experiments: a run's `Target` resolved once, the experiment created once (safely in parallel), found
in milliseconds, and its artifact location.

A run's lifecycle resolves its destination once (:func:`target`) and opens its experiment once per process
(:func:`open_experiment`); :func:`ensure_experiment` is the uncached call underneath.
"""

from __future__ import annotations

import contextlib
import logging
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

from qpp.tracking import _mlflow_sqlite, schema, store
from qpp.tracking.environment import configure_environment
from qpp.tracking.locks import creation_lock, file_identity, store_message
from qpp.tracking.store import check_store, client, mlflow_version, remove_database
from qpp.tracking.uri import TrackingError, check_server, is_server, resolve_uri, sqlite_path

log = logging.getLogger(__name__)

CHECKED_TAG = schema.CHECKED_WITH_MLFLOW
"""Experiment tag: the MLflow version whose store (schema verified) last opened the experiment in
`ensure_experiment`; what lets :func:`known_experiment` trust a SQLite store without importing MLflow."""


# --------------------------------------------------------------------------------------------------
# A run's destination, resolved once


def _get(node: Any, key: str, default: Any = None) -> Any:
    if node is None:
        return default
    getter = getattr(node, "get", None)
    value = getter(key, default) if getter is not None else getattr(node, key, default)
    return default if value is None else value


def experiment_name(cfg: Any) -> str:
    """``tracking.experiment``, else the experiment config's ``name``, else ``default``."""
    name = _get(_get(cfg, "tracking"), "experiment")
    if name:
        return str(name)
    experiment = _get(cfg, "experiment")
    name = _get(experiment, "name") if isinstance(experiment, Mapping) or hasattr(experiment, "get") else None
    return str(name) if name else "default"


def artifact_location_for(uri: str, experiment: str, artifacts: str | None = None) -> str | None:
    """Artifact location of a new experiment: ``<artifacts root>/<experiment>`` as a file URI.

    The artifacts root is ``tracking.artifacts`` if given, else ``mlartifacts/`` beside the SQLite file.
    On a server: None (the server decides), unless ``tracking.artifacts`` is given.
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


@dataclass(frozen=True)
class Target:
    """Where a run is logged, resolved once (:func:`target`): the store's absolute URI, the MLflow experiment's
    name, and the artifact location of the experiment if this run creates it (None: the server decides)."""

    uri: str
    experiment: str
    artifact_location: str | None = None

    @property
    def db(self) -> Path | None:
        """The SQLite file of the store; None for a server or another database."""
        return sqlite_path(self.uri)

    @property
    def server(self) -> bool:
        """True when the store is an http(s) tracking server."""
        return is_server(self.uri)


def target(cfg: Any) -> Target:
    """The `Target` of a config: ``tracking.uri`` resolved (`resolve_uri`), `experiment_name`, and the artifact
    location (`artifact_location_for`, from ``tracking.artifacts``). Raises TrackingError."""
    node = _get(cfg, "tracking")
    uri = resolve_uri(_get(node, "uri"))
    name = experiment_name(cfg)
    return Target(uri, name, artifact_location_for(uri, name, _get(node, "artifacts")))


# --------------------------------------------------------------------------------------------------
# Creating (once) and finding an experiment


def ensure_experiment(uri: str, name: str, artifact_location: str | None = None) -> str:
    """Create (once) the store's schema and the experiment `name`; return its id.

    Safe to call from parallel processes: on SQLite, schema and experiment are created under a file lock
    beside the database (``<db>-lock``); on a server, a concurrent "already exists" is read back. A
    deleted experiment of that name is an error (MLflow would refuse to log into it).
    `artifact_location` None means :func:`artifact_location_for` (``mlartifacts/<name>`` beside SQLite).
    A store that cannot be written (a read-only or full folder) is a one-line TrackingError naming it, and a
    database file this call created but could not fill with the schema is removed again.
    """
    return _ensure(resolve_uri(uri), name, artifact_location)


def _ensure(uri: str, name: str, artifact_location: str | None) -> str:
    """`ensure_experiment` on a resolved URI."""
    configure_environment()
    if is_server(uri):
        check_server(uri)
    if artifact_location is None:
        artifact_location = artifact_location_for(uri, name)
    db = sqlite_path(uri)
    lock = creation_lock(db) if db is not None else contextlib.nullcontext()
    new_db = db is not None and not db.exists()
    if db is not None:
        check_store(uri)  # created whole, or refused before a lock file is made beside another program's file
    from mlflow.exceptions import MlflowException
    from sqlalchemy.exc import SQLAlchemyError

    try:
        with lock:
            try:
                c = client(uri)
                exp = c.get_experiment_by_name(name)
                if exp is None:
                    try:
                        tags = {CHECKED_TAG: mlflow_version()} if db is not None else None
                        return c.create_experiment(name, artifact_location=artifact_location, tags=tags)
                    except MlflowException as e:
                        if e.error_code != "RESOURCE_ALREADY_EXISTS":
                            raise
                        exp = c.get_experiment_by_name(name)
                        if exp is None:
                            raise
            except (MlflowException, SQLAlchemyError) as e:
                if new_db:
                    remove_database(db)
                raise TrackingError(f"tracking store {uri}: {store_message(e)}") from None
    except OSError as e:  # the lock file beside the database: a read-only or full folder
        raise TrackingError(f"tracking.uri={uri}: cannot write {e.filename or db}: {e.strerror or e}") from None
    if exp.lifecycle_stage != "active":
        raise TrackingError(
            f"MLflow experiment '{name}' is deleted; restore it (mlflow experiments restore "
            f"--experiment-id {exp.experiment_id}) or choose another name with tracking.experiment=NAME"
        )
    if db is not None:
        warn_foreign_artifacts(uri, name, exp.artifact_location)
    if db is not None and exp.tags.get(CHECKED_TAG) != mlflow_version():
        with contextlib.suppress(MlflowException, SQLAlchemyError):  # only a shortcut for the next sweep is lost
            c.set_experiment_tag(exp.experiment_id, CHECKED_TAG, mlflow_version())
    return exp.experiment_id


_OPENED: dict[Target, tuple[str, tuple[str, int, int] | None]] = {}
_LOCATIONS: dict[tuple, str] = {}
"""Artifact locations of the experiments this process asked for (`experiment_artifact_location`)."""
"""Experiments this process has opened (:func:`open_experiment`): their id and the SQLite file's identity."""


def _file_identity(db: Path | None) -> tuple[str, int, int] | None:
    return None if db is None else file_identity(db)


def open_experiment(t: Target) -> str:
    """`ensure_experiment` of the target, once per process: the id again while the store's file is the same
    one (a store replaced or removed since is opened anew), or while the server answers (`check_server`: a dead
    server is one line for every job, not MLflow's retries and traceback)."""
    known = _OPENED.get(t)
    if known is not None and known[1] == _file_identity(t.db) and (known[1] is not None or t.db is None):
        if t.server:
            check_server(t.uri)
        return known[0]
    experiment_id = _ensure(t.uri, t.experiment, t.artifact_location)
    _OPENED[t] = (experiment_id, _file_identity(t.db))
    return experiment_id


def experiment_artifact_location(t: Target, experiment_id: str, client: Any) -> str:
    """The experiment's artifact location, asked of the store once per process and experiment (while the store's
    file is the same one)."""
    key = (t, experiment_id, _file_identity(t.db))
    location = _LOCATIONS.get(key)
    if location is None:
        location = _LOCATIONS[key] = client.get_experiment(experiment_id).artifact_location
    return location


def forget() -> None:
    """Forget what this process knows of its stores (experiments opened, stores checked, cached clients): for a
    test that replaces a store at the same path."""
    _OPENED.clear()
    _LOCATIONS.clear()
    store.forget()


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
        return _mlflow_sqlite.checked_experiment(db, name, CHECKED_TAG, mlflow_version())
    except (sqlite3.Error, PackageNotFoundError):
        return None


# --------------------------------------------------------------------------------------------------
# Artifacts of a copied store


def foreign_artifacts(uri: str, name: str, location: str | None) -> str | None:
    """A warning when experiment `name` of SQLite store `uri` keeps its artifacts in the default folder of
    another store's place (``<X>/mlartifacts/<name>`` with X not the store's folder): a store copied or moved
    from X, whose new runs would write into X. None otherwise."""
    db = sqlite_path(uri)
    if db is None or not location or not location.startswith("file://"):
        return None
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
