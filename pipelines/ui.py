"""``make mlflow-ui``: the MLflow UI on the store, opening every experiment on its runs table.

    python -m pipelines.ui                                  # http://127.0.0.1:5000, the embedded store
    python -m pipelines.ui --port 5001 --store sqlite:////abs/mlflow.db
    python -m pipelines.ui --print-only                     # prepare the store and print the links, no server

Before it starts the UI, by default as
``mlflow server --app-name qpp-ui --host 127.0.0.1 --port 5000 --workers 1 --backend-store-uri URI``, it gives
every active experiment of the store (`qpp.tracking.ui`):

* the model-training kind, and links (through the opener page ``/qpp/``) that open its runs table, its runs'
  pages and the experiments list in the model-training navigation;
* a saved view (*Views* menu: "qpp: runs by variant"): columns, groups by variant label (and map), charts of
  every group; an experiment of more than 100 runs gets one link per preset (or variant), each whole groups;
* a description: what the experiment is (a paper table's means), its presets, maps, seeds, variants and run
  count; a description a user has edited in the UI is kept.

docs/mlflow-ui.md describes the loop: links, views, groups, pictures (``python -m pipelines.show RUN_ID``).

A port already in use is one ``error:`` line and exit status 2 (`pipelines.cli.run`). The UI binds to 127.0.0.1 unless
``--host`` says otherwise (MLflow has no authentication: never bind a public address).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from pipelines import cli as shell
from qpp.tracking import ui

DEFAULT_HOST, DEFAULT_PORT = ui.DEFAULT_HOST, ui.DEFAULT_PORT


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
    uri, base, prepared = ui.prepare(args.store, args.host, args.port, args.workers, check_port=not args.print_only,
                                     conf_dir=str(shell.conf_dir()))
    print(ui.listing(uri, base, prepared))
    sys.stdout.flush()
    if not args.print_only:
        ui.serve(uri, args.host, args.port, args.workers)
    return 0


if __name__ == "__main__":
    shell.main_block(main)
