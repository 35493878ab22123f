"""The MLflow UI server of ``make mlflow-ui``: MLflow's own app, plus one small page, the *opener* (`OPEN_PATH`).

MLflow's UI shows its GenAI navigation (Evaluations, Traces, Judges) unless the URL says
``workflowType=machine_learning`` or the browser stored the model-training choice (local storage
``mlflow.workflowType_v1``, written when a user clicks the UI's *Model training* switch). The links the UI
makes itself (a run's page, the experiments list) carry no ``workflowType``, so a run clicked in the runs table
opened in the GenAI navigation. The opener stores the model-training choice (and that the MLflow Assistant
panel, a GenAI feature, is closed) in the browser, then goes on to the UI page named after its ``#``:
``http://127.0.0.1:5000/qpp/#/experiments/1/runs?...`` opens ``http://127.0.0.1:5000/#/experiments/1/runs?...``.

`create_app` is the factory ``mlflow server --app-name qpp-ui`` serves (entry point group ``mlflow.app`` in
pyproject.toml); nothing is registered at import.
"""

from __future__ import annotations

from typing import Any

APP_NAME = "qpp-ui"
"""The entry point name (``mlflow server --app-name``)."""

OPEN_PATH = "/qpp/"
"""The opener's path on the UI server."""

STORED = {
    "mlflow.workflowType_v1": "machine_learning",
    "mlflow.assistant.panelOpen_v1": False,
    "mlflow.assistant.fab.autoOpenedOnFirstLoad_v1": True,
}
"""What the opener stores in the browser (keys and JSON values as MLflow's UI 3.x reads them)."""

PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>qpp: opening the MLflow UI</title></head>
<body><p>Opening the MLflow UI in its model-training view&hellip;</p>
<script>
var stored = %s;
try { for (var k in stored) { window.localStorage.setItem(k, JSON.stringify(stored[k])); } } catch (e) {}
window.location.replace("../" + (window.location.hash || "#/experiments?workflowType=machine_learning"));
</script>
<noscript>This page needs JavaScript: open <a href="../">the MLflow UI</a> and choose <em>Model training</em>
at the top left.</noscript>
</body></html>
"""


def page() -> str:
    """The opener's HTML."""
    import json

    return PAGE % json.dumps(STORED)


def _open() -> Any:
    from flask import Response

    return Response(page(), mimetype="text/html", headers={"Cache-Control": "no-store"})


def create_app() -> Any:
    """MLflow's server app (its FastAPI app wrapping the Flask one) with the opener added to the Flask app."""
    from mlflow.server import app as flask_app
    from mlflow.server.fastapi_app import app

    if "qpp_open" not in flask_app.view_functions:
        flask_app.add_url_rule(OPEN_PATH, "qpp_open", _open)
    return app


def available() -> bool:
    """Whether ``mlflow server --app-name qpp-ui`` finds this app (the installed qpp declares the entry point)."""
    from importlib.metadata import entry_points

    return any(e.name == APP_NAME for e in entry_points(group="mlflow.app"))
