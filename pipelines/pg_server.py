"""A cluster-grade tracking store: an MLflow tracking server backed by PostgreSQL, in a project folder.

    python -m pipelines.pg_server start [--dir pgserver] [--port 5001] [--pg-port 5433]   # prints the URI
    python -m pipelines.pg_server stop  [--dir pgserver]
    python -m pipelines.pg_server status [--dir pgserver]

(``make mlflow-server-pg`` runs ``start``.) What start does, and what it needs (Debian's ``postgresql``, the
``[postgres]`` extra), is in `qpp.tracking.pg_server`. Runs then go there with ``tracking=postgres`` (or
``tracking=server tracking.uri=http://127.0.0.1:PORT``). A missing binary or driver, a port in use, or a server
that does not come up is one ``error: ...`` line and exit status 2 (`pipelines.cli.run`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pipelines import cli as shell
from qpp.tracking import pg_server


def main(argv: list[str] | None = None) -> int:
    """``python -m pipelines.pg_server``: `command`, a ServerError one ``error:`` line and exit status 2
    (`pipelines.cli.run`)."""
    return shell.run(lambda: command(argv))


def command(argv: list[str] | None = None) -> int:
    """Start, stop or report the servers of a folder; the exit status."""
    parser = argparse.ArgumentParser(prog="python -m pipelines.pg_server", description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=("start", "stop", "status"))
    parser.add_argument("--dir", type=Path, default=None,
                        help="server folder (default: <project root>/pgserver; an installed qpp: ./pgserver)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="the MLflow server's address (a cluster's head node: its internal address, never public)")
    parser.add_argument("--port", type=int, default=pg_server.DEFAULT_PORT)
    parser.add_argument("--pg-port", type=int, default=pg_server.DEFAULT_PG_PORT)
    parser.add_argument("--workers", type=int, default=2, help="the MLflow server's worker processes")
    args = parser.parse_args(argv)
    root = args.dir if args.dir is not None else (shell.checkout_root() or Path.cwd()) / "pgserver"
    if args.command == "start":
        uri = pg_server.start(root, args.port, args.pg_port, args.workers, args.host)
        default = args.port == pg_server.DEFAULT_PORT and args.host == "127.0.0.1"
        print(f"MLflow tracking server on PostgreSQL: {uri} (folder {root.absolute()}); run with "
              f"tracking=postgres{'' if default else f' tracking.uri={uri}'}")
    elif args.command == "stop":
        pg_server.stop(root)
        print(f"stopped the servers of {root.absolute()}")
    else:
        uri = pg_server.status(root)
        print(uri or "not running")
        return 0 if uri else 1
    return 0


if __name__ == "__main__":
    shell.main_block(main)
