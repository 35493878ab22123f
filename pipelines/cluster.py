"""A single-node SLURM cluster on this machine and the PostgreSQL-backed MLflow server, for submitit_slurm sweeps.

    python -m pipelines.cluster up     [--dir cluster] [--server-dir pgserver] [--port 5001] [--pg-port 5433]
    python -m pipelines.cluster down   [--dir cluster]
    python -m pipelines.cluster status [--dir cluster]
    python -m pipelines.cluster env    [--dir cluster]      # prints: export SLURM_CONF=...

(``make cluster-up`` / ``make cluster-down``.) `up` and `down` may be run any number of times; `up` refuses in one
line when a package is missing, naming the install command. What each does is in `qpp.cluster.control`, and
what the daemons need in a sandbox in docs/cluster.md. SLURM's commands (and the submitit launcher, which calls
them) find the cluster through SLURM_CONF, which `up` prints. Errors: one ``error:`` line, exit status 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pipelines import cli as shell


def main(argv: list[str] | None = None) -> int:
    """``python -m pipelines.cluster``: `command`; a ClusterError or ServerError is one line, exit status 2."""
    return shell.run(lambda: command(argv))


def command(argv: list[str] | None = None) -> int:
    """Bring the cluster up or down, report it, or print its SLURM_CONF; the exit status."""
    from qpp import cluster
    from qpp.cluster.layout import Ports
    from qpp.tracking import pg_server

    parser = argparse.ArgumentParser(prog="python -m pipelines.cluster", description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=("up", "down", "status", "env"))
    parser.add_argument("--dir", type=Path, default=None, help="cluster folder (default: <project root>/cluster)")
    parser.add_argument("--server-dir", type=Path, default=None,
                        help="the MLflow server's folder (default: <project root>/pgserver, as make mlflow-server-pg)")
    parser.add_argument("--port", type=int, default=pg_server.DEFAULT_PORT, help="the MLflow server's port")
    parser.add_argument("--pg-port", type=int, default=pg_server.DEFAULT_PG_PORT, help="PostgreSQL's port")
    defaults = Ports()
    for field in ("slurmctld", "slurmd", "slurmdbd", "mariadb"):
        parser.add_argument(f"--{field}-port", type=int, default=getattr(defaults, field), help=f"{field}'s port")
    args = parser.parse_args(argv)
    base = shell.checkout_root() or Path.cwd()
    root = (args.dir or base / "cluster").absolute()
    layout = cluster.Layout(root)
    if args.command == "up":
        ports = Ports(args.slurmctld_port, args.slurmd_port, args.slurmdbd_port, args.mariadb_port)
        layout, uri = cluster.up(root, (args.server_dir or base / "pgserver").absolute(), ports, args.port,
                                 args.pg_port)
        info = layout.read_info()
        print(f"SLURM cluster up: node {info['node']}, partition debug, folder {root}; MLflow server on "
              f"PostgreSQL: {uri}")
        print(f"export SLURM_CONF={layout.slurm_conf}")
    elif args.command == "down":
        stopped = cluster.down(root, args.server_dir.absolute() if args.server_dir else None)
        print(f"stopped {', '.join(stopped) if stopped else 'no daemon (none was running)'} and the MLflow server "
              f"of {root}")
    elif args.command == "status":
        st = cluster.status(root)
        for name, pid in st.pids.items():
            print(f"{name}: {'pid ' + str(pid) if pid else 'not running'}")
        print(f"node: {st.node or 'unknown'}")
        print(f"MLflow server: {st.server or 'not running'}")
        return 0 if st.up else 1
    else:
        print(f"export SLURM_CONF={layout.slurm_conf}")
    return 0


if __name__ == "__main__":
    shell.main_block(main)
