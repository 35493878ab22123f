"""``make mlflow-ui``: the MLflow UI on the store, opening every experiment on its runs table.

    python -m pipelines.ui                                  # http://127.0.0.1:5000, the embedded store
    python -m pipelines.ui --port 5001 --store sqlite:////abs/mlflow.db
    python -m pipelines.ui --print-only                     # prepare the store and print the links, no server

MLflow 3.18's UI opens an experiment in its GenAI view and shows Dataset, Source and Models as the runs
table's columns, with charts of the first 10 runs only. Before it starts the UI, by default as
``mlflow server --host 127.0.0.1 --port 5000 --workers 1 --backend-store-uri URI``, this entry gives every
active experiment of the store what MLflow's UI reads for that:

* the experiment tag ``mlflow.experimentKind=custom_model_development`` (the model-training kind; set only
  when the experiment has none), and URLs with ``workflowType=machine_learning`` (the UI's own switch
  between its GenAI and model-training views, read from the URL before the browser's stored choice);
* a saved view (`VIEW_KEY`, listed in the runs page's *Views* menu as `VIEW_NAME`): the experiment tag
  ``mlflow.sharedViewState.qpp`` in the format the UI's *Save view* writes (a name, times, and the view state),
  holding the runs table's columns (`COLUMNS`), the grouping (tag ``qpp.preset``, and ``qpp.variant``
  when the runs carry it), and charts over every run or group (``runsHiddenMode=SHOW_ALL``). The printed
  URL ``#/experiments/<id>/runs?viewStateShareKey=qpp&workflowType=machine_learning`` loads it;
* a description (``mlflow.note.content``, the experiment page's About text): what the experiment is, the
  paper's means where it is a paper table, and its presets, maps, seeds and run count. A description a
  user has edited in the UI is kept (`AUTO_NOTE_TAG` remembers the text this entry last wrote).

A port already in use is one ``error:`` line and exit status 2. The UI binds to 127.0.0.1 unless
``--host`` says otherwise (MLflow has no authentication: never bind a public address).
"""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import argparse  # noqa: E402
import errno  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import socket  # noqa: E402
import sys  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import Any  # noqa: E402
from urllib.parse import quote  # noqa: E402

from pipelines import cli as shell  # noqa: E402
from qpp.errors import QppError  # noqa: E402

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 5000

VIEW_KEY = "qpp"
"""The saved view's share key: experiment tag ``mlflow.sharedViewState.<VIEW_KEY>``, URL ``viewStateShareKey``."""

VIEW_TAG = "mlflow.sharedViewState." + VIEW_KEY
KIND_TAG = "mlflow.experimentKind"
KIND = "custom_model_development"
"""MLflow's experiment kind of model training (the other kinds are GenAI ones)."""
NOTE_TAG = "mlflow.note.content"
AUTO_NOTE_TAG = "qpp.auto_description"
"""Experiment tag: the description this entry last wrote; a note that differs from it was edited by a user."""

GROUP_TAGS = ("qpp.preset", "qpp.variant")
"""The runs table's grouping, outermost first (tags that no run of the experiment has are left out)."""

COLUMNS = (
    ("tags", "qpp.preset"), ("tags", "qpp.variant"), ("tags", "qpp.map"), ("params", "seed"),
    ("metrics", "episodes_to_convergence"), ("metrics", "converged"), ("metrics", "path_over_optimal"),
    ("metrics", "n_episodes"), ("metrics", "train_seconds"),
)
"""The runs table's columns, in order (MLflow's column keys are ``<group>.`<name>```); a tag, param or metric
that no run of the experiment has is left out."""

EXPERIMENT_NOTES = {
    "ablation_ladder": "Ablation ladder: q with the paper's switches added one at a time (L, B, C, S, T, P, "
                       "PT, E, R, D) on env1; each rung against its parent.",
    "ablation_loo": "Leave-one-out ablation: dyna_sspfq with each switch removed in turn, on env1.",
    "baselines": "Classical baselines the paper never compared with (Dyna-Q, prioritized sweeping, "
                 "Watkins Q(lambda)) beside q and dyna_sspfq, same loop and convergence criterion.",
    "movingai": "Moving AI benchmark maps, sampled scenarios, 8 moves: 6 presets.",
    "scaling": "Scaling study: 5 presets on random maps 16..128 (log-log slopes; censored runs hit a cap).",
}
"""Headlines of the experiments that are not paper tables (a paper table's comes from qpp.report.paper)."""


class UIError(QppError, RuntimeError):
    """A user's mistake (busy port, unusable store): one ``error:`` line, exit status 2."""


def column_key(group: str, name: str) -> str:
    """MLflow's runs-table column key: ``tags.`qpp.preset```, ``metrics.`converged```."""
    return f"{group}.`{name}`"


def runs_url(base: str, experiment_id: str) -> str:
    """The URL that opens the experiment's runs table, model-training view, with the saved view."""
    return (f"{base.rstrip('/')}/#/experiments/{quote(str(experiment_id))}/runs"
            f"?viewStateShareKey={VIEW_KEY}&workflowType=machine_learning")


def headline(name: str) -> str | None:
    """What the experiment is: a paper table's caption and the paper's means, or `EXPERIMENT_NOTES`."""
    from qpp.report.paper import PAPER_RUNS, PAPER_TABLES

    spec = PAPER_TABLES.get(name)
    if spec is None:
        return EXPERIMENT_NOTES.get(name)
    base, better = spec.paper(spec.baseline), spec.paper(spec.improved)
    where = f"on {spec.map} after training on env1" if spec.transfer else f"on {spec.map}"
    return (f"Table {spec.number}: {spec.baseline} vs {spec.improved} {where}, {PAPER_RUNS} seeds; paper means "
            f"{base.mean:.2f} ({spec.baseline}) vs {better.mean:.2f} ({spec.improved}) episodes to convergence.")


@dataclass
class Facts:
    """What the runs of one experiment hold (from one search)."""

    runs: int
    finished: int
    presets: list[str]
    maps: list[str]
    seeds: list[int]
    tags: set[str]
    params: set[str]
    metrics: set[str]


def collect(client: Any, experiment_id: str) -> Facts:
    """Facts of every run of the experiment (active runs, all statuses)."""
    from mlflow.entities import ViewType

    runs, token = [], None
    while True:
        page = client.search_runs([experiment_id], run_view_type=ViewType.ACTIVE_ONLY, max_results=5000,
                                  page_token=token)
        runs.extend(page)
        token = page.token
        if not token:
            break
    tags, params, metrics = set(), set(), set()
    presets, maps, seeds = set(), set(), set()
    for r in runs:
        tags.update(r.data.tags)
        params.update(r.data.params)
        metrics.update(r.data.metrics)
        presets.add(r.data.tags.get("qpp.preset"))
        maps.add(r.data.tags.get("qpp.map"))
        seed = r.data.params.get("seed")
        if seed is not None and seed.isdigit():
            seeds.add(int(seed))
    return Facts(runs=len(runs), finished=sum(r.info.status == "FINISHED" for r in runs),
                 presets=sorted(p for p in presets if p), maps=sorted(m for m in maps if m), seeds=sorted(seeds),
                 tags=tags, params=params, metrics=metrics)


def _seed_text(seeds: Sequence[int]) -> str:
    if not seeds:
        return "no seeds"
    if list(seeds) == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"seeds {seeds[0]}..{seeds[-1]}"
    return "seeds " + ", ".join(map(str, seeds)) if len(seeds) <= 10 else f"{len(seeds)} seeds"


def _listing(items: Sequence[str], limit: int = 12) -> str:
    return ", ".join(items) if len(items) <= limit else ", ".join(items[:limit]) + f" and {len(items) - limit} more"


def description(name: str, facts: Facts) -> str:
    """The experiment's description (Markdown, the UI renders it): headline, then what its runs hold."""
    lines = [headline(name) or f"qpp experiment `{name}`."]
    lines.append("")
    lines.append(f"{facts.runs} runs ({facts.finished} FINISHED): presets {_listing(facts.presets) or 'none'}; "
                 f"maps {_listing(facts.maps) or 'none'}; {_seed_text(facts.seeds)}.")
    lines.append("")
    group = " and ".join(f"`{t}`" for t in GROUP_TAGS if t in facts.tags) or "nothing"
    lines.append(f"The runs table opened by `make mlflow-ui` is grouped by {group}; every run's own description "
                 "says its preset, switches, map, seed and outcome. Edit this text freely: `make mlflow-ui` "
                 "keeps an edited description.")
    return "\n".join(lines)


def view_state(facts: Facts) -> dict[str, Any]:
    """The saved view (MLflow's shared view state): columns, grouping and charts over every run or group."""
    present = {"tags": facts.tags, "params": facts.params, "metrics": facts.metrics}
    columns = [column_key(g, n) for g, n in COLUMNS if n in present[g]]
    groups = [{"mode": "tag", "groupByData": t} for t in GROUP_TAGS if t in facts.tags]
    return {
        "selectedColumns": columns,
        "columnOrder": [],
        "runsHiddenMode": "SHOW_ALL",
        "groupBy": {"aggregateFunction": "average", "groupByKeys": groups} if groups else None,
        "groupsExpanded": {},
        "useGroupedValuesInCharts": True,
        "hideEmptyCharts": True,
        "viewMaximized": False,
        "runListHidden": False,
        "isAccordionReordered": False,
        "globalLineChartConfig": {"xAxisKey": "step", "lineSmoothness": 0, "selectedXAxisMetricKey": ""},
    }


VIEW_NAME = "qpp: runs by preset"
"""The saved view's name in the UI's *Views* list."""


def saved_view(state: dict[str, Any], current: str | None) -> str | None:
    """The saved-view tag value for `state` (MLflow's envelope: name, createdAt, updatedAt in ms, and the view
    state as a JSON string), or None when `current` already holds that state."""
    import time

    text = json.dumps(state, sort_keys=True)
    created = None
    if current:
        try:
            old = json.loads(current)
            if old.get("state") == text:
                return None
            created = int(old["createdAt"])
        except (ValueError, TypeError, KeyError, AttributeError):
            pass
    now = int(time.time() * 1000)
    return json.dumps({"name": VIEW_NAME, "createdAt": created or now, "updatedAt": now, "state": text})


@dataclass
class Prepared:
    experiment_id: str
    name: str
    runs: int
    url: str


def prepare_store(uri: str, base: str) -> list[Prepared]:
    """Give every active experiment of the store at `uri` its kind, saved view and description; its URL.

    Idempotent: a second call writes nothing new. The Default experiment is listed only when it has runs.
    """
    from mlflow.entities import ViewType

    from qpp import tracking

    client = tracking.client(uri)
    done = []
    for exp in client.search_experiments(view_type=ViewType.ACTIVE_ONLY, order_by=["name ASC"]):
        facts = collect(client, exp.experiment_id)
        if exp.name == "Default" and facts.runs == 0:
            continue
        tags = exp.tags
        wanted = {}
        view = saved_view(view_state(facts), tags.get(VIEW_TAG))
        if view is not None:
            wanted[VIEW_TAG] = view
        if KIND_TAG not in tags:
            wanted[KIND_TAG] = KIND
        note = description(exp.name, facts)
        if tags.get(NOTE_TAG) in (None, "", tags.get(AUTO_NOTE_TAG)):
            wanted[NOTE_TAG] = note
            wanted[AUTO_NOTE_TAG] = note
        for key, value in wanted.items():
            if tags.get(key) != value:
                client.set_experiment_tag(exp.experiment_id, key, value)
        done.append(Prepared(exp.experiment_id, exp.name, facts.runs, runs_url(base, exp.experiment_id)))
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


def server_command(uri: str, host: str, port: int, workers: int = 1) -> list[str]:
    """The command line of the venv's MLflow UI: ``mlflow server`` (what ``mlflow ui`` runs, but with a worker
    count: ``mlflow ui`` starts 4 uvicorn workers, ~1 minute on a loaded 2-core machine, for one browser)."""
    exe = shutil.which("mlflow", path=os.path.dirname(sys.executable)) or shutil.which("mlflow") or "mlflow"
    return [exe, "server", "--host", host, "--port", str(port), "--backend-store-uri", uri,
            "--workers", str(workers)]


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m pipelines.ui", description=__doc__.splitlines()[0])
    p.add_argument("--host", default=DEFAULT_HOST, help=f"address to bind (default {DEFAULT_HOST}, this machine only)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT})")
    p.add_argument("--store", default=None, help="tracking URI (default: the embedded store, mlflow.db at the root)")
    p.add_argument("--workers", type=int, default=1, help="server worker processes (default 1)")
    p.add_argument("--print-only", action="store_true", help="prepare the store and print the links; no server")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pipelines.ui``: `serve`, a user's mistake one ``error:`` line and exit status 2
    (`pipelines.cli.run`)."""
    return shell.run(lambda: serve(argv))


def serve(argv: Sequence[str] | None = None) -> int:
    """Prepare the store, print one URL per experiment, then run the MLflow UI server in this process (exec)."""
    args = parse_args(argv)
    from qpp import tracking

    try:
        if not 0 < args.port < 65536:
            raise UIError(f"--port {args.port}: must be 1..65535")
        if not 1 <= args.workers <= 64:
            raise UIError(f"--workers {args.workers}: must be 1..64")
        uri = tracking.resolve_uri(args.store)
        if tracking.is_server(uri):
            raise UIError(f"--store {uri}: a tracking server has its own UI; open {uri} in a browser")
        if not args.print_only:
            check_port_free(args.host, args.port)
        tracking.configure_environment()
        host = f"[{args.host}]" if ":" in args.host else args.host
        base = f"http://{host}:{args.port}"
        db = tracking.sqlite_path(uri)
        if db is not None and not db.exists():
            prepared = []
        else:
            prepared = prepare_store(uri, base)
    except QppError:
        raise  # one line, exit 2 (pipelines.cli.run)
    except Exception as e:  # noqa: BLE001 - a store MLflow cannot open (locked, foreign, newer schema)
        from qpp.tracking import _store_message

        raise UIError(f"tracking store {uri}: {_store_message(e)}") from None
    if not prepared:
        print(f"no experiments in {uri} yet (make reproduce, or python -m pipelines.train ...); UI at {base}")
    else:
        print(f"MLflow UI on {uri}; each experiment opens on its runs table, grouped by preset (and variant):")
        width = max(len(p.name) for p in prepared)
        for p in prepared:
            print(f"  {p.name:<{width}}  {p.runs:>5} runs  {p.url}")
    sys.stdout.flush()
    if args.print_only:
        return 0
    command = server_command(uri, args.host, args.port, args.workers)
    os.environ.setdefault("MLFLOW_SERVER_ENABLE_JOB_EXECUTION", "false")  # the GenAI job runner: not used here
    os.execv(command[0], command)
    return 0  # pragma: no cover - execv does not return


if __name__ == "__main__":
    shell.main_block(main)
