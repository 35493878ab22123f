"""A single-node SLURM cluster on this machine, from Debian's packages, for `hydra/launcher=submitit_slurm`.

`up` / `down` / `status` (``python -m pipelines.cluster``, ``make cluster-up`` / ``make cluster-down``): munged,
MariaDB and slurmdbd (SLURM's accounting, which ``sacct`` and so submitit read), slurmctld and slurmd, all on
127.0.0.1 with their files in one folder (`qpp.cluster.layout`), and the PostgreSQL-backed MLflow server
(`qpp.tracking.pg_server`). What the daemons need in a sandbox is in docs/cluster.md.
"""

from qpp.cluster.control import INSTALL, Status, down, missing, status, up
from qpp.cluster.daemon_steps import slurm_env
from qpp.cluster.daemons import ClusterError
from qpp.cluster.layout import Layout, Ports

__all__ = ["INSTALL", "ClusterError", "Layout", "Ports", "Status", "down", "missing", "slurm_env", "status", "up"]
