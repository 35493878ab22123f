"""The files of a single-node cluster folder, and the text of its configs (slurm.conf, slurmdbd.conf).

Everything the cluster writes lives under one folder (``cluster/`` at the project root by default): the munge key,
the daemons' sockets, pid files, logs, SLURM's state and spool, and MariaDB's data (SLURM's accounting database,
which ``sacct`` and so submitit read). Nothing is written under /etc or /var.
"""

from __future__ import annotations

import json
import socket
from dataclasses import asdict, dataclass
from pathlib import Path

CLUSTER_NAME = "qpp"
"""SLURM's ClusterName (SLURM_CLUSTER_NAME in a job)."""

PARTITION = "debug"
"""The one partition (the default one: jobs need no ``--partition``)."""


@dataclass(frozen=True)
class Ports:
    """The TCP ports of the cluster's daemons, all on 127.0.0.1 (away from SLURM's and MySQL's own defaults)."""

    slurmctld: int = 16817
    """The controller's port (SlurmctldPort)."""
    slurmd: int = 16818
    """The node daemon's port (SlurmdPort)."""
    slurmdbd: int = 16819
    """The accounting daemon's port (DbdPort)."""
    mariadb: int = 13306
    """MariaDB's port (slurmdbd's StoragePort)."""


@dataclass(frozen=True)
class Layout:
    """The paths of a cluster folder."""

    root: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", self.root.expanduser().absolute())

    @property
    def slurm_conf(self) -> Path:
        return self.root / "slurm.conf"

    @property
    def slurmdbd_conf(self) -> Path:
        """slurmdbd reads slurmdbd.conf beside slurm.conf (from SLURM_CONF's folder); mode 600 (the DB password)."""
        return self.root / "slurmdbd.conf"

    @property
    def munge(self) -> Path:
        """The munge key, seed and log (mode 700)."""
        return self.root / "munge"

    @property
    def munge_key(self) -> Path:
        return self.munge / "munge.key"

    @property
    def run(self) -> Path:
        """Sockets and pid files (mode 755: munged refuses a socket folder others cannot enter)."""
        return self.root / "run"

    @property
    def munge_socket(self) -> Path:
        return self.run / "munge.socket"

    @property
    def mariadb_socket(self) -> Path:
        return self.run / "mariadb.sock"

    @property
    def log(self) -> Path:
        return self.root / "log"

    @property
    def state(self) -> Path:
        """slurmctld's StateSaveLocation."""
        return self.root / "state"

    @property
    def spool(self) -> Path:
        """slurmd's SlurmdSpoolDir."""
        return self.root / "spool"

    @property
    def mariadb(self) -> Path:
        """MariaDB's data folder."""
        return self.root / "mariadb"

    @property
    def db_password(self) -> Path:
        return self.root / "munge" / "db-password"

    @property
    def info(self) -> Path:
        """cluster.json: the ports and node name of the running cluster, and its daemons' pids."""
        return self.root / "cluster.json"

    def read_info(self) -> dict:
        try:
            return json.loads(self.info.read_text())
        except (OSError, ValueError):
            return {}

    def write_info(self, info: dict) -> None:
        self.info.write_text(json.dumps(info, indent=1) + "\n")


def node_name() -> str:
    """This machine's short host name: the node's NodeName (slurmd finds itself by it)."""
    return socket.gethostname().split(".")[0]


def slurm_conf(layout: Layout, ports: Ports, node: str, hardware: str) -> str:
    """slurm.conf for one node on 127.0.0.1; `hardware` is the node's ``slurmd -C`` description (CPUs=...).

    Plugins that need no cgroups (a sandbox may have none writable): proctrack/linuxproc (a job's processes
    by their parent chain), task/none, jobacct_gather/linux (from /proc). Accounting through slurmdbd, so that
    ``sacct`` (which submitit polls for a job's state) answers."""
    sock = layout.munge_socket
    return "\n".join([
        "# written by `python -m pipelines.cluster up`; rewritten at each start of a stopped cluster",
        f"ClusterName={CLUSTER_NAME}",
        f"SlurmctldHost={node}(127.0.0.1)",
        f"SlurmctldPort={ports.slurmctld}",
        f"SlurmdPort={ports.slurmd}",
        "SlurmUser=root",
        "SlurmdUser=root",
        "AuthType=auth/munge",
        # cred_expire also bounds how long a requeued job waits before it may start again (default 120 s)
        f"AuthInfo=socket={sock},cred_expire=20",
        "CredType=cred/munge",
        f"StateSaveLocation={layout.state}",
        f"SlurmdSpoolDir={layout.spool}",
        f"SlurmctldPidFile={layout.run / 'slurmctld.pid'}",
        f"SlurmdPidFile={layout.run / 'slurmd.pid'}",
        f"SlurmctldLogFile={layout.log / 'slurmctld.log'}",
        f"SlurmdLogFile={layout.log / 'slurmd.log'}",
        "ProctrackType=proctrack/linuxproc",
        "TaskPlugin=task/none",
        "JobAcctGatherType=jobacct_gather/linux",
        "AccountingStorageType=accounting_storage/slurmdbd",
        "AccountingStorageHost=localhost",
        f"AccountingStoragePort={ports.slurmdbd}",
        # for slurmdbd, AccountingStoragePass names the munge socket of the connection to slurmdbd
        f"AccountingStoragePass={sock}",
        "SelectType=select/cons_tres",
        "SelectTypeParameters=CR_Core",
        "SwitchType=switch/none",
        "MpiDefault=none",
        # a node set DOWN by hand stays down until `up` (or scontrol update state=resume) returns it
        "ReturnToService=1",
        "KillWait=15",
        "SchedulerType=sched/backfill",
        f"NodeName={node} NodeAddr=127.0.0.1 {hardware} State=UNKNOWN",
        f"PartitionName={PARTITION} Nodes={node} Default=YES MaxTime=INFINITE State=UP",
        "",
    ])


def slurmdbd_conf(layout: Layout, ports: Ports, password: str) -> str:
    """slurmdbd.conf: slurmdbd on 127.0.0.1, its database in the folder's MariaDB (user ``slurm`` over TCP)."""
    return "\n".join([
        "# written by `python -m pipelines.cluster up`",
        "AuthType=auth/munge",
        f"AuthInfo=socket={layout.munge_socket}",
        "DbdHost=localhost",
        "DbdAddr=127.0.0.1",
        f"DbdPort={ports.slurmdbd}",
        "SlurmUser=root",
        "StorageType=accounting_storage/mysql",
        "StorageHost=127.0.0.1",
        f"StoragePort={ports.mariadb}",
        "StorageUser=slurm",
        f"StoragePass={password}",
        "StorageLoc=slurm_acct_db",
        f"PidFile={layout.run / 'slurmdbd.pid'}",
        f"LogFile={layout.log / 'slurmdbd.log'}",
        "",
    ])


def ports_of(info: dict) -> Ports:
    """The Ports recorded in cluster.json (the defaults where none are)."""
    return Ports(**{k: int(v) for k, v in info.get("ports", {}).items() if k in asdict(Ports())})
