"""What each daemon of the single-node cluster is: where its program is (`program`), the folder's files and
configs it reads (`prepare`, `init_mariadb`), its foreground command line (`argv_of`) and the check that it
answers (`ready_check`). `qpp.cluster.control` starts and stops them in order.
"""

from __future__ import annotations

import os
import secrets
import shutil

from qpp.cluster import daemons as d
from qpp.cluster.daemons import ClusterError
from qpp.cluster.layout import Layout, Ports, node_name, slurm_conf, slurmdbd_conf

__all__ = ["PORT_OF", "argv_of", "init_mariadb", "node_state", "prepare", "program", "ready_check", "registered",
           "run_checked", "slurm_env", "sql"]


def program(name: str) -> str | None:
    """The path of program `name` (PATH, then the sbin folders a non-login root shell may lack)."""
    found = shutil.which(name)
    if found:
        return found
    for folder in ("/usr/sbin", "/sbin", "/usr/bin"):
        if os.access(f"{folder}/{name}", os.X_OK):
            return f"{folder}/{name}"
    return None


def slurm_env(layout: Layout) -> dict[str, str]:
    """This environment with SLURM_CONF naming the folder's slurm.conf (SLURM's commands and daemons read it)."""
    return {**os.environ, "SLURM_CONF": str(layout.slurm_conf)}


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
