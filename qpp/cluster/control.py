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
import secrets
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from qpp.cluster import daemons as d
from qpp.cluster.daemons import ClusterError
from qpp.cluster.layout import Layout, Ports, node_name, ports_of, slurm_conf, slurmdbd_conf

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


def program(name: str) -> str | None:
    """The path of program `name` (PATH, then the sbin folders a non-login root shell may lack)."""
    found = shutil.which(name)
    if found:
        return found
    for folder in ("/usr/sbin", "/sbin", "/usr/bin"):
        if os.access(f"{folder}/{name}", os.X_OK):
            return f"{folder}/{name}"
    return None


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


def slurm_env(layout: Layout) -> dict[str, str]:
    """This environment with SLURM_CONF naming the folder's slurm.conf (SLURM's commands and daemons read it)."""
    return {**os.environ, "SLURM_CONF": str(layout.slurm_conf)}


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


def node_state(layout: Layout, node: str) -> str | None:
    """The node's state as sinfo prints it (``idle``, ``down*``...), None when slurmctld does not answer."""
    proc = d.quiet([program("sinfo") or "sinfo", "-h", "-N", "-n", node, "-o", "%T"], slurm_env(layout))
    return proc.stdout.strip() or None if proc.returncode == 0 else None


def prepare(layout: Layout, ports: Ports) -> str:
    """Folders, the munge key, the DB password and both configs (a stopped cluster's are rewritten); the node."""
    for path, mode in ((layout.root, 0o755), (layout.munge, 0o700), (layout.run, 0o755), (layout.log, 0o755),
                       (layout.state, 0o700), (layout.spool, 0o755)):
        path.mkdir(parents=True, exist_ok=True)
        path.chmod(mode)
    if not layout.munge_key.is_file():
        tmp = layout.munge / "munge.key.tmp"
        tmp.unlink(missing_ok=True)
        run_checked([program("mungekey") or "mungekey", "--create", "--keyfile", str(tmp)], "mungekey")
        tmp.chmod(0o600)
        tmp.rename(layout.munge_key)
    if not layout.db_password.is_file():
        layout.db_password.write_text(secrets.token_hex(16) + "\n")
        layout.db_password.chmod(0o600)
    node = node_name()
    probe = d.quiet([program("slurmd") or "slurmd", "-C"])
    first = probe.stdout.splitlines()[0] if probe.returncode == 0 and probe.stdout else ""
    hardware = " ".join(w for w in first.split() if not w.startswith("NodeName=")) or f"CPUs={os.cpu_count() or 1}"
    layout.slurm_conf.write_text(slurm_conf(layout, ports, node, hardware))
    layout.slurmdbd_conf.write_text(slurmdbd_conf(layout, ports, layout.db_password.read_text().strip()))
    layout.slurmdbd_conf.chmod(0o600)
    return node


def run_checked(argv: list[str], what: str, env: dict[str, str] | None = None) -> str:
    """Run a setup command; a failure is a ClusterError with the end of its output."""
    proc = d.quiet(argv, env, timeout=d.START_TIMEOUT)
    if proc.returncode != 0:
        text = " | ".join((proc.stderr or proc.stdout).strip().splitlines()[-3:])
        raise ClusterError(f"{what} failed (exit {proc.returncode}): {text}")
    return proc.stdout


def init_mariadb(layout: Layout) -> None:
    """MariaDB's system tables in ``mariadb/`` (once; built beside it and renamed, so a kill leaves no half)."""
    if (layout.mariadb / "mysql").is_dir():
        return
    tmp = layout.root / "mariadb.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    run_checked([program("mariadb-install-db") or "mariadb-install-db", "--no-defaults", "--user=root",
                 f"--datadir={tmp}", "--auth-root-authentication-method=socket", "--skip-test-db"],
                "mariadb-install-db")
    shutil.rmtree(layout.mariadb, ignore_errors=True)
    tmp.rename(layout.mariadb)


def sql(layout: Layout, statement: str) -> d.subprocess.CompletedProcess:
    """`statement` through MariaDB's socket as its root (socket authentication: this process is root)."""
    return d.quiet([program("mariadb") or "mariadb", "--no-defaults", "-S", str(layout.mariadb_socket), "-u", "root",
                    "-e", statement])


def argv_of(name: str, layout: Layout, ports: Ports, node: str) -> list[str]:
    """The foreground command line of daemon `name`."""
    conf = str(layout.slurm_conf)
    return {
        "munged": [program("munged"), "--foreground", f"--key-file={layout.munge_key}",
                   f"--socket={layout.munge_socket}", f"--pid-file={layout.run / 'munged.pid'}",
                   f"--log-file={layout.munge / 'munged.log'}", f"--seed-file={layout.munge / 'munged.seed'}"],
        "mariadbd": [program("mariadbd"), "--no-defaults", "--user=root", f"--datadir={layout.mariadb}",
                     f"--socket={layout.mariadb_socket}", f"--port={ports.mariadb}", "--bind-address=127.0.0.1",
                     f"--pid-file={layout.run / 'mariadbd.pid'}", f"--log-error={layout.log / 'mariadb.log'}",
                     "--skip-name-resolve", "--innodb-lock-wait-timeout=900"],
        "slurmdbd": [program("slurmdbd"), "-D"],
        "slurmctld": [program("slurmctld"), "-D", "-f", conf],
        "slurmd": [program("slurmd"), "-D", "-f", conf, "-N", node],
    }[name]


def ready_check(name: str, layout: Layout, ports: Ports, node: str):
    """A no-argument check that daemon `name` answers."""
    env = slurm_env(layout)
    return {
        "munged": lambda: d.quiet([program("munge") or "munge", "-n", "-S", str(layout.munge_socket)]).returncode == 0,
        "mariadbd": lambda: sql(layout, "SELECT 1").returncode == 0,
        "slurmdbd": lambda: d.port_open(ports.slurmdbd),
        "slurmctld": lambda: "UP" in d.quiet([program("scontrol") or "scontrol", "ping"], env).stdout,
        "slurmd": lambda: registered(node_state(layout, node)),
    }[name]


def registered(state: str | None) -> bool:
    """Whether a node in `state` (``sinfo %T``) has registered: known, and responding (no ``*``)."""
    return bool(state) and not state.endswith("*") and state != "unknown"


PORT_OF = {"mariadbd": "mariadb", "slurmdbd": "slurmdbd", "slurmctld": "slurmctld", "slurmd": "slurmd"}
"""The Ports field of each daemon that listens."""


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
