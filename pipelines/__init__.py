"""Thin Hydra entry points over the qpp library (``python -m pipelines.train ...``).

The app, not the library, knows where the project is: `ROOT`, and the embedded store `DEFAULT_STORE` that
``tracking.uri: null`` means, which every entry point gives the library through `configure`.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
"""The project folder (the parent of ``pipelines/``): ``conf/``, the embedded store and its ``mlartifacts/``."""

DEFAULT_STORE = ROOT / "mlflow.db"
"""The embedded SQLite store: what ``tracking.uri: null`` means for runs, the report and ``make mlflow-ui``."""


def configure() -> None:
    """The library's environment for an entry point (`qpp.tracking.configure_environment`: telemetry off,
    bounded HTTP calls) with `DEFAULT_STORE` as the default store. Call it before MLflow is imported."""
    from qpp.tracking import configure_environment

    configure_environment(default_store=DEFAULT_STORE)
