"""``make mlflow-ui``'s library side: every experiment of a store opened on its runs table, and the MLflow UI.

MLflow 3.18's UI opens an experiment in its GenAI view and shows Dataset, Source and Models as the runs
table's columns, with charts of the first 10 runs only. Before it starts the UI, by default as
``mlflow server --app-name qpp-ui --host 127.0.0.1 --port 5000 --workers 1 --backend-store-uri URI``
(:func:`server_command`), :func:`prepare` gives every active experiment of the store what MLflow's UI reads:

* the experiment tag ``mlflow.experimentKind=custom_model_development`` (the model-training kind; set only
  when the experiment has none), and links through the opener page (`qpp.tracking.ui_app`), which stores the
  model-training navigation in the browser, so that a run's page and the experiments list open in it too;
* a saved view (`qpp.tracking.ui_view`): the runs table grouped by variant label (and map), its columns, and
  charts over every group; an experiment with more runs than the UI loads at once gets one link per preset (or
  variant) so that no group is averaged over part of its runs;
* a description (``mlflow.note.content``, `qpp.tracking.ui_notes`): what the experiment is, the paper's means
  where it is a paper table, and its presets, maps, seeds, variants and run count. A description a user has
  edited in the UI is kept (`AUTO_NOTE_TAG` remembers the text this module last wrote);
* runs logged before variant labels existed get their tag ``qpp.variant_label`` (`qpp.variant.readable_label`);
* MLflow's own ``Default`` experiment, when it has no run, is deleted (restorable: ``mlflow experiments restore
  --experiment-id 0``): qpp's single runs go to ``default``, so the list shows one default experiment.

A busy port or an unusable store is a :class:`UIError` (one line). The UI binds to 127.0.0.1 unless told
otherwise (MLflow has no authentication: never bind a public address).
"""

from __future__ import annotations

import errno
import os
import shutil
import socket
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field

from qpp.errors import QppError
from qpp.tracking import schema, ui_app
from qpp.tracking.store import client as tracking_client
from qpp.tracking.store import store_message
from qpp.tracking.ui_notes import EXPERIMENT_NOTES, Facts, collect, description, headline  # noqa: F401
from qpp.tracking.ui_view import (PAGE, VIEW_KEY, VIEW_NAME, VIEW_TAG, Link, column_key, grouping_text,  # noqa: F401
                                  is_qpp_view, link_lines, links, runs_url, saved_view, view_state)
from qpp.tracking.uri import is_server, resolve_uri, sqlite_path

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 5000

KIND_TAG = "mlflow.experimentKind"
KIND = "custom_model_development"
"""MLflow's experiment kind of model training (the other kinds are GenAI ones)."""
NOTE_TAG = schema.NOTE
AUTO_NOTE_TAG = schema.AUTO_DESCRIPTION
"""Experiment tag: the description this entry last wrote; a note that differs from it was edited by a user."""
MLFLOW_DEFAULT = ("0", "Default")
"""MLflow's own default experiment (id, name), which every store has."""


class UIError(QppError, RuntimeError):
    """A user's mistake (busy port, unusable store): one ``error:`` line, exit status 2."""


@dataclass
class Prepared:
    """One experiment of the store, prepared: its links (each with its URL) and what was written."""

    experiment_id: str
    name: str
    runs: int
    links: list[tuple[Link, str]] = field(default_factory=list)
    labelled: int = 0
    """Runs that got their ``qpp.variant_label`` tag now (logged before labels existed)."""

    @property
    def url(self) -> str:
        """The first link's URL (the only one of an experiment of at most `PAGE` runs)."""
        return self.links[0][1]


def prepare_store(uri: str, base: str, conf_dir: str | None = None) -> list[Prepared]:
    """Give every active experiment of the store at `uri` its kind, saved view, description and labels; its links
    (`base`: the UI's address, or its opener page). MLflow's ``Default`` experiment is deleted when it has no run.

    Idempotent: a second call writes nothing new. `conf_dir`: the conf/ folder that labels are read from.
    """
    from mlflow.entities import ViewType

    client = tracking_client(uri)
    done = []
    for exp in client.search_experiments(view_type=ViewType.ACTIVE_ONLY, order_by=["name ASC"]):
        facts = collect(client, exp.experiment_id, conf_dir)
        if (exp.experiment_id, exp.name) == MLFLOW_DEFAULT and facts.runs == 0:
            client.delete_experiment(exp.experiment_id)
            continue
        for run_id, label in facts.unlabelled.items():
            client.set_tag(run_id, schema.VARIANT_LABEL, label)
        tags = exp.tags
        wanted = {}
        found = links(facts)
        for link in found:
            view = saved_view(view_state(facts, link.search), tags.get(link.tag), link.name)
            if view is not None:
                wanted[link.tag] = view
        if KIND_TAG not in tags:
            wanted[KIND_TAG] = KIND
        note = description(exp.name, facts, grouping_text(facts))
        if tags.get(NOTE_TAG) in (None, "", tags.get(AUTO_NOTE_TAG)):
            wanted[NOTE_TAG] = note
            wanted[AUTO_NOTE_TAG] = note
        for key, value in wanted.items():
            if tags.get(key) != value:
                client.set_experiment_tag(exp.experiment_id, key, value)
        current = {link.tag for link in found}
        for key in tags:
            if is_qpp_view(key) and key not in current:  # a view of an earlier split of the runs
                client.delete_experiment_tag(exp.experiment_id, key)
        urls = [(link, runs_url(base, exp.experiment_id, link.key)) for link in found]
        done.append(Prepared(exp.experiment_id, exp.name, facts.runs, urls, len(facts.unlabelled)))
    return done


def check_port_free(host: str, port: int) -> None:
    """UIError unless `host`:`port` can be bound (a server already listening there, or no such address)."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as e:
        raise UIError(f"--host {host}: not an address of this machine ({e.strerror})") from None
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn does: TIME_WAIT is no conflict
        try:
            s.bind(address)
        except OSError as e:
            if e.errno == errno.EADDRINUSE:
                raise UIError(f"port {port} on {host} is already in use (another MLflow UI?); stop it or choose "
                              f"another port: make mlflow-ui PORT={port + 1}") from None
            raise UIError(f"cannot listen on {host}:{port}: {e.strerror or e}") from None


def server_command(uri: str, host: str, port: int, workers: int = 1, opener: bool = True) -> list[str]:
    """The command line of the venv's MLflow UI: ``mlflow server`` (what ``mlflow ui`` runs, but with a worker
    count: ``mlflow ui`` starts 4 uvicorn workers, ~1 minute on a loaded 2-core machine, for one browser), with
    the opener page (``--app-name qpp-ui``, `qpp.tracking.ui_app`) when `opener`."""
    exe = shutil.which("mlflow", path=os.path.dirname(sys.executable)) or shutil.which("mlflow") or "mlflow"
    app = ["--app-name", ui_app.APP_NAME] if opener else []
    return [exe, "server", *app, "--host", host, "--port", str(port), "--backend-store-uri", uri,
            "--workers", str(workers)]


def prepare(store: str | None, host: str, port: int, workers: int = 1, check_port: bool = True,
            conf_dir: str | None = None) -> tuple[str, str, list[Prepared]]:
    """Check the arguments, resolve `store` (None: the default store) and `prepare_store` it: (the store's URI,
    the UI's base URL, its experiments). A store not created yet has none. UIError or TrackingError (one line).
    The links go through the opener page when the installed qpp has it (`qpp.tracking.ui_app.available`)."""
    if not 0 < port < 65536:
        raise UIError(f"--port {port}: must be 1..65535")
    if not 1 <= workers <= 64:
        raise UIError(f"--workers {workers}: must be 1..64")
    uri = resolve_uri(store)
    if is_server(uri):
        raise UIError(f"--store {uri}: a tracking server has its own UI; open {uri} in a browser")
    if check_port:
        check_port_free(host, port)
    base = f"http://{f'[{host}]' if ':' in host else host}:{port}"
    db = sqlite_path(uri)
    if db is not None and not db.exists():
        return uri, base, []
    opener = base + ui_app.OPEN_PATH if ui_app.available() else base
    try:
        return uri, base, prepare_store(uri, opener, conf_dir)
    except Exception as e:  # noqa: BLE001 - a store MLflow cannot open (locked, foreign, newer schema)
        raise UIError(f"tracking store {uri}: {store_message(e)}") from None


def listing(uri: str, base: str, prepared: Sequence[Prepared]) -> str:
    """What ``make mlflow-ui`` prints: each experiment's run count and link (or links, `ui_view.link_lines`)."""
    if not prepared:
        return f"no experiments in {uri} yet (make reproduce, or python -m pipelines.train ...); UI at {base}"
    width = max(len(p.name) for p in prepared)
    lines = [f"MLflow UI on {uri}; each link opens an experiment's runs table, grouped by variant (and map):"]
    for p in prepared:
        lines += link_lines(p.name, p.runs, p.links, width)
    labelled = sum(p.labelled for p in prepared)
    if labelled:
        lines.append(f"({labelled} runs logged before variant labels existed got their qpp.variant_label tag)")
    return "\n".join(lines)


def serve(uri: str, host: str, port: int, workers: int = 1) -> None:
    """Replace this process with the MLflow UI server on the store (`server_command`); does not return."""
    command = server_command(uri, host, port, workers, opener=ui_app.available())
    os.environ.setdefault("MLFLOW_SERVER_ENABLE_JOB_EXECUTION", "false")  # the GenAI job runner: not used here
    os.execv(command[0], command)
