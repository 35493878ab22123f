"""Where the store is: the tracking URI resolved (once), the server checked, credentials kept out of text.

``tracking.uri`` null means the default store, which the entry point gives (`configure_environment`'s
`default_store`: ``pipelines`` gives ``<project root>/mlflow.db``); a relative SQLite path is made absolute
against the current folder, so that every job of a sweep writes the same file. MLflow's file store is refused.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable
from pathlib import Path
from urllib.parse import unquote, urlparse

from qpp.errors import QppError, one_line

DEFAULT_STORE_VAR = "QPP_DEFAULT_STORE"
"""Environment variable holding the default store's URI (what ``tracking.uri: null`` means); the entry points
set it (`configure_environment`), and worker processes inherit it."""

SERVER_CHECK_TIMEOUT = 3.0
"""Seconds to wait for a tracking server's /health before giving up with a TrackingError."""


class TrackingError(QppError, RuntimeError):
    """The tracking store cannot be used (unreachable server, unsupported URI): one line, a user's error."""

    def __init__(self, message: str):
        super().__init__(scrub(one_line(message)))


# --------------------------------------------------------------------------------------------------
# Credentials


_USERINFO = re.compile(r"(?P<scheme>\b[A-Za-z][A-Za-z0-9+.-]*://)(?![/\s])[^\s'\"`<>]*@")
"""A URI's user info: after ``scheme://`` (not ``scheme:///``, a path), everything up to its last ``@`` (a password
may hold ``/``, ``@`` and ``:``, percent-encoded or not)."""

_AUTHORITY = re.compile(r"([A-Za-z][A-Za-z0-9+.-]*://)(?!/)(.*)")

_QUOTES = ("'", '"')
"""Hydra's quotes of an override's value (``tracking.uri='http://...'``)."""


def scrub(text: str) -> str:
    """`text` with the user info (``user:password@``) of every URI in it removed."""
    return _USERINFO.sub(lambda m: m.group("scheme"), text)


def split_userinfo(uri: str) -> tuple[str, str | None]:
    """(`uri` without its user info, the user info): everything between ``scheme://`` and the last ``@`` (None:
    `uri` has none)."""
    m = _AUTHORITY.fullmatch(uri)
    at = m.group(2).rfind("@") if m else -1
    if m is None or at < 0:
        return uri, None
    return m.group(1) + m.group(2)[at + 1:], m.group(2)[:at]


def _refuse(key: str, value: str, why: str) -> TrackingError:
    return TrackingError(f"{key}={scrub(value)}: {why} would reach Hydra's files; give the URI without it and "
                         "the credentials in the environment (MLFLOW_TRACKING_USERNAME and MLFLOW_TRACKING_PASSWORD "
                         "for an http(s) server, the database driver's own, e.g. PGPASSWORD, for a database)")


def take_credentials(args: Iterable[str]) -> list[str]:
    """Command-line `args` with the user info of a ``tracking.uri=http(s)://user:password@host`` removed, in every
    spelling (Hydra's quotes, ``+``/``++``, a password holding ``/``, ``@``, ``:`` or percent-escapes); the
    credentials go into ``MLFLOW_TRACKING_USERNAME`` and ``MLFLOW_TRACKING_PASSWORD`` instead (what MLflow's
    client and :func:`check_server` authenticate with), so that neither Hydra's files, the config, the params
    nor a command line written anywhere ever holds the password. Called before Hydra sees the command line.

    A password that cannot be moved so (in a sweep over several URIs, or in a database URI) is a TrackingError
    whose text holds no password."""
    out = []
    for arg in args:
        key, sep, value = arg.partition("=")
        if not sep or key.lstrip("+~") != "tracking.uri":
            out.append(arg)
            continue
        quote = value[0] if len(value) > 1 and value[0] in _QUOTES and value[-1] == value[0] else ""
        inner = value[1:-1] if quote else value.strip()
        if not quote and (re.match(r"\w+\(|\[", inner) or "," in inner):  # a Hydra sweep or list
            if _USERINFO.search(inner):
                raise _refuse(key, inner, "user info in a sweep over several URIs")
            out.append(arg)
            continue
        uri, userinfo = split_userinfo(inner)
        if userinfo is None:
            out.append(arg)
            continue
        user, colon, password = userinfo.partition(":")
        if urlparse(uri).scheme.lower() not in ("http", "https"):
            if colon:
                raise _refuse(key, inner, "a password in a database URI")
            out.append(arg)
            continue
        os.environ["MLFLOW_TRACKING_USERNAME"] = unquote(user)
        if colon:
            os.environ["MLFLOW_TRACKING_PASSWORD"] = unquote(password)
        out.append(f"{key}={quote}{uri}{quote}")
    return out


def _server_auth() -> tuple[str, str] | None:
    user = os.environ.get("MLFLOW_TRACKING_USERNAME")
    return (user, os.environ.get("MLFLOW_TRACKING_PASSWORD", "")) if user else None


# --------------------------------------------------------------------------------------------------
# URIs


def default_store_uri() -> str:
    """The default store (`DEFAULT_STORE_VAR`, set by the entry point), resolved; TrackingError without one."""
    given = os.environ.get(DEFAULT_STORE_VAR, "").strip()
    if not given:
        raise TrackingError("tracking.uri is not set and no default store was given: give tracking.uri="
                            "sqlite:///PATH.db or http://HOST:PORT (the pipelines entry points default to "
                            "<project root>/mlflow.db)")
    return resolve_uri(given)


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


def _real(path: Path) -> str:
    """`path` absolute, every symlink followed (as far as it exists)."""
    return os.path.realpath(path.expanduser().absolute())


def resolve_uri(uri: str | None) -> str:
    """The absolute tracking URI for ``tracking.uri`` (None: the default store, `default_store_uri`).

    A relative SQLite path, or a bare ``*.db``/``*.sqlite`` path, is made absolute against the current
    directory (so that every job, whatever its working directory, writes to the same file), with its symlinks
    followed (two names of one file are one store: the same locks, leases and artifact folder). MLflow's file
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
        return "sqlite:///" + _real(path) + (f"?{query}" if query else "")
    if scheme in ("", "file") and Path(uri.removeprefix("file://")).suffix in (".db", ".sqlite", ".sqlite3"):
        return "sqlite:///" + _real(Path(uri.removeprefix("file://")))
    if scheme in ("", "file"):
        raise TrackingError(
            f"tracking.uri={uri}: MLflow's file store is not supported; "
            "use sqlite:///PATH.db (or a PATH.db) or http://HOST:PORT"
        )
    return uri  # postgresql://, mysql://, databricks ...: passed through as is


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
