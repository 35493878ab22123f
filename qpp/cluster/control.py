"""Bringing the single-node cluster up and down: `up`, `down`, `status` (``python -m pipelines.cluster``).

`up` starts, in this order and each only when it is not running yet: munged (a key of the folder's own), MariaDB
(SLURM's accounting database, created once), slurmdbd, slurmctld, slurmd (the one node, this machine, on
127.0.0.1), then the PostgreSQL-backed MLflow server (`qpp.tracking.pg_server`). It waits for each daemon's
own answer (a munge credential, a SQL query, the port, ``scontrol ping``, the node's state), and returns a node
an administrator left DOWN or DRAINED to service. `down` cancels the cluster's jobs, waits until they are gone,
then stops the daemons in the reverse order and the MLflow server. Both may be run any number of times.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from qpp.cluster import daemons as d
from qpp.cluster.daemon_steps import (PORT_OF, argv_of, init_mariadb, node_state, prepare, program, ready_check,
                                      slurm_env, sql)
from qpp.cluster.daemons import ClusterError
from qpp.cluster.layout import Layout, Ports, ports_of

INSTALL = "apt-get install -y slurm-wlm slurmdbd mariadb-server munge postgresql"
"""What Debian needs for `up` (as root)."""

PROGRAMS = ("munged", "mungekey", "munge", "mariadbd", "mariadb-install-db", "mariadb", "slurmdbd", "slurmctld",
            "slurmd", "sbatch", "sacct", "scontrol", "squeue", "sinfo", "scancel")
"""The programs `up` runs (from the packages of `INSTALL`)."""

ORDER = ("munged", "mariadbd", "slurmdbd", "slurmctld", "slurmd")
"""The daemons in their start order (`down` stops them in the reverse one)."""

USABLE = ("idle", "mixed", "allocated", "completing")
"""Node states (``sinfo %T``) in which the node takes jobs."""

JOBS_GONE_TIMEOUT = 120.0
"""Seconds `down` waits for cancelled jobs to end (SIGTERM, then SIGKILL after SLURM's KillWait)."""


def missing() -> str | None:
    """One line naming what is not installed (and the install command), or None when all is there."""
    from qpp.tracking import pg_server

    absent = [name for name in PROGRAMS if program(name) is None]
    try:
        pg_server.pg_bin("initdb")
    except pg_server.ServerError:
        absent.append("initdb")
    if not absent:
        return None
    return f"the single-node cluster needs {', '.join(absent)}, not installed here; on Debian: {INSTALL}"


@dataclass
class Status:
    """What runs of a cluster folder."""

    pids: dict[str, int | None]
    """Each daemon's pid, None when it is not running."""
    node: str | None
    """The node's state (``sinfo %T``), None when slurmctld does not answer."""
    server: str | None
    """The MLflow server's URI, None when it does not answer."""

    @property
    def up(self) -> bool:
        return all(self.pids.values()) and self.node in USABLE and self.server is not None


def running(layout: Layout) -> dict[str, int | None]:
    """Each daemon's pid when a process of this folder runs it (pid from cluster.json or its pid file)."""
    recorded = layout.read_info().get("pids", {})
    found: dict[str, int | None] = {}
    for name in ORDER:
        pids = [recorded.get(name), d.pid_file(layout.run / f"{name}.pid")]
        found[name] = next((p for p in pids if d.ours(p, layout.root)), None)
    return found


def up(root: Path, server_dir: Path, ports: Ports = Ports(), server_port: int | None = None,
       pg_port: int | None = None) -> tuple[Layout, str]:
    """Start what of the cluster and its MLflow server is not running; (the layout, the server's URI)."""
    from qpp.tracking import pg_server

    problem = missing()
    if problem:
        raise ClusterError(problem)
    if os.geteuid() != 0:
        raise ClusterError("the single-node cluster runs slurmd, which starts jobs as their users: run it as root")
    layout = Layout(root)
    pids = running(layout)
    info = layout.read_info()
    if any(pids.values()) and info.get("node"):
        ports, node = ports_of(info), info["node"]  # a running cluster keeps its configs
    else:
        node = prepare(layout, ports)
    env = slurm_env(layout)
    for name in ORDER:
        if pids[name]:
            continue
        if name == "mariadbd":
            init_mariadb(layout)
        port = getattr(ports, PORT_OF[name]) if name in PORT_OF else None
        if port is not None and not d.port_free(port):
            raise ClusterError(f"port {port} on 127.0.0.1 (for {name}) is in use; choose another with "
                               f"--{PORT_OF[name]}-port")
        log = layout.log / f"{name}.out"
        pids[name] = d.spawn(name, argv_of(name, layout, ports, node), log, env, layout.root)
        layout.write_info({"node": node, "ports": asdict(ports), "pids": pids})
        d.wait_ready(name, ready_check(name, layout, ports, node), pids[name], log)
        if name == "mariadbd":
            password = layout.db_password.read_text().strip()
            grant = (f"CREATE USER IF NOT EXISTS 'slurm'@'127.0.0.1' IDENTIFIED BY '{password}'; "
                     f"ALTER USER 'slurm'@'127.0.0.1' IDENTIFIED BY '{password}'; "
                     "GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1';")
            proc = sql(layout, grant)
            if proc.returncode != 0:
                raise ClusterError(f"MariaDB: cannot create slurmdbd's user: {proc.stderr.strip()}")
    resume(layout, node)
    defaults = (pg_server.DEFAULT_PORT, pg_server.DEFAULT_PG_PORT)
    uri = pg_server.start(server_dir, server_port or defaults[0], pg_port or defaults[1])
    layout.write_info({"node": node, "ports": asdict(ports), "pids": pids,
                       "server": {"dir": str(Path(server_dir).absolute()), "uri": uri}})
    return layout, uri


def resume(layout: Layout, node: str) -> None:
    """Return a node left DOWN or DRAINED (``scontrol update state=down``) to service; wait until it takes jobs."""
    scontrol = program("scontrol") or "scontrol"
    deadline = time.monotonic() + d.START_TIMEOUT
    while True:
        state = node_state(layout, node) or ""
        if state in USABLE:
            return
        if state.startswith(("down", "drain")) and not state.endswith("*"):
            d.quiet([scontrol, "update", f"nodename={node}", "state=resume"], slurm_env(layout))
        if time.monotonic() > deadline:
            raise ClusterError(f"node {node} is {state or 'not known to slurmctld'}; see {layout.log}")
        time.sleep(0.5)


def cancel_jobs(layout: Layout) -> None:
    """Cancel every job of the cluster and wait until none is left (a job ignoring SIGTERM: SIGKILL)."""
    env = slurm_env(layout)
    squeue, scancel = program("squeue") or "squeue", program("scancel") or "scancel"

    def jobs() -> list[str]:
        proc = d.quiet([squeue, "-h", "-o", "%A"], env)
        return proc.stdout.split() if proc.returncode == 0 else []

    left = jobs()
    if left:
        d.quiet([scancel, *left], env)
    deadline = time.monotonic() + JOBS_GONE_TIMEOUT
    while left and time.monotonic() < deadline:
        time.sleep(0.5)
        left = jobs()
    if left:
        d.quiet([scancel, "--signal=KILL", *left], env)


def down(root: Path, server_dir: Path | None = None) -> list[str]:
    """Stop the cluster's jobs, daemons and MLflow server; the names of the daemons that were running."""
    from qpp.tracking import pg_server

    layout = Layout(root)
    pids = running(layout)
    if pids["slurmctld"]:
        cancel_jobs(layout)
    for name in reversed(ORDER):
        if pids[name]:
            d.stop(pids[name])
    info = layout.read_info()
    folder = server_dir or info.get("server", {}).get("dir")
    if folder:
        pg_server.stop(Path(folder))
    if info:
        layout.write_info({**info, "pids": {}})
    return [name for name in ORDER if pids[name]]


def status(root: Path) -> Status:
    """The daemons, the node and the MLflow server of a cluster folder."""
    from qpp.tracking import pg_server

    layout = Layout(root)
    info = layout.read_info()
    pids = running(layout)
    node = node_state(layout, info["node"]) if pids["slurmctld"] and info.get("node") else None
    server = info.get("server", {}).get("dir")
    return Status(pids, node, pg_server.status(Path(server)) if server else None)
