"""The one place that sets MLflow's environment defaults (telemetry off, bounded HTTP calls) and the default store.

Entry points call `configure_environment` first, before MLflow is imported (``pipelines`` gives it the project's
``mlflow.db`` as the default store), and so does the tests' conftest; the functions of this package that talk to
MLflow call it too. Nothing is set at import.
"""

from __future__ import annotations

import logging
import os
import warnings

from qpp.tracking._mlflow import QUIET_LOGGERS
from qpp.tracking.uri import DEFAULT_STORE_VAR

_FILTERED = False


def configure_environment(default_store: str | os.PathLike | None = None) -> None:
    """Environment variables, warning filters and logger levels for quiet, bounded MLflow calls.

    `default_store` (a ``*.db`` path or a tracking URI) becomes what ``tracking.uri: null`` means
    (`qpp.tracking.uri.DEFAULT_STORE_VAR`, inherited by worker processes). Idempotent. Environment variables
    are only defaults (``setdefault``): a user's own value wins.
    """
    global _FILTERED
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    # a reachable server that hangs must not block a sweep forever; a dead one is caught by check_server
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_TIMEOUT", "30")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "2")
    os.environ.setdefault("MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR", "1")
    os.environ.setdefault("MLFLOW_SUPPRESS_PRINTING_URL_TO_STDOUT", "true")  # one "View run" line per run
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")  # no bar per downloaded artifact
    if default_store is not None:
        os.environ.setdefault(DEFAULT_STORE_VAR, os.fspath(default_store))
    if _FILTERED:
        return
    _FILTERED = True
    warnings.filterwarnings("ignore", message=r".*``noload`` loader strategy is deprecated.*")
    warnings.filterwarnings("ignore", category=DeprecationWarning, module=r"sqlalchemy\..*")
    warnings.filterwarnings("ignore", category=FutureWarning, module=r"mlflow\..*")
    for name in QUIET_LOGGERS:
        logging.getLogger(name).setLevel(logging.WARNING)
