"""A cluster-grade tracking store: an MLflow tracking server backed by PostgreSQL, in a project folder.

`start` (``python -m pipelines.pg_server start``, ``make mlflow-server-pg``), `stop`, `status`. The first
start initialises a PostgreSQL database cluster in ``DIR/data`` (``initdb``; as root, as the ``postgres`` user
through ``runuser``: PostgreSQL refuses to run as root) with a superuser ``qpp`` whose random password is kept in ``DIR/password`` (mode 600), creates the
database ``mlflow``, and starts PostgreSQL on 127.0.0.1:PG_PORT (its socket in ``DIR/socket``) and the MLflow
tracking server on 127.0.0.1:PORT (``--host`` to change) with that database as its backend store and
``DIR/artifacts`` as the artifact root the server serves. Later starts reuse the cluster. Runs then go there
with ``tracking=postgres`` (or ``tracking=server tracking.uri=http://127.0.0.1:PORT``). Both servers bind to
127.0.0.1 by default (MLflow has no authentication; PostgreSQL always, only the MLflow server talks to it).
PostgreSQL's binaries come from Debian's ``postgresql`` package (found on PATH or in
``/usr/lib/postgresql/*/bin``); the server's database driver from ``pip install -e '.[postgres]'``.

A missing binary or driver, a port in use, or a server that does not come up is a :class:`ServerError` (one
line).
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from qpp.errors import QppError
from qpp.tracking.environment import configure_environment

DEFAULT_PORT = 5001
"""The MLflow server's port (``make mlflow-server``'s SQLite server keeps 5000)."""

DEFAULT_PG_PORT = 5433
"""PostgreSQL's port (5432 is left to a system cluster)."""

START_TIMEOUT = 180.0
"""Seconds to wait for PostgreSQL and for the MLflow server's /health (its first start creates the schema)."""

USER = "qpp"
"""The cluster's superuser, owner of the ``mlflow`` database."""


class ServerError(QppError, RuntimeError):
    """The server cannot be started or stopped: one line for the user."""


@dataclass
class Layout:
    """The files of a server folder."""

    root: Path

    @property
    def data(self) -> Path:
        return self.root / "data"

    @property
    def socket(self) -> Path:
        return self.root / "socket"

    @property
    def password(self) -> Path:
        return self.root / "password"

    @property
    def artifacts(self) -> Path:
        return self.root / "artifacts"

    @property
    def state(self) -> Path:
        return self.root / "server.json"

    def read_state(self) -> dict:
        try:
            return json.loads(self.state.read_text())
        except (OSError, ValueError):
            return {}


def pg_bin(name: str) -> str:
    """The PostgreSQL program `name` (initdb, pg_ctl): on PATH, else the newest /usr/lib/postgresql/*/bin."""
    found = shutil.which(name)
    if found:
        return found
    versions = sorted(Path("/usr/lib/postgresql").glob("*/bin"), key=lambda p: int(p.parent.name)
                      if p.parent.name.isdigit() else 0)
    for folder in reversed(versions):
        if (folder / name).is_file():
            return str(folder / name)
    raise ServerError(f"PostgreSQL's {name} is not installed; on Debian: apt-get install -y postgresql")


def _as_owner(argv: list[str]) -> list[str]:
    """`argv` run as the cluster's owner: as is, or as the ``postgres`` user when this process is root."""
    if os.geteuid() != 0:
        return argv
    runuser = shutil.which("runuser")
    if runuser is None:
        raise ServerError("running as root needs runuser (util-linux) to start PostgreSQL as the postgres user")
    return [runuser, "-u", "postgres", "--", *argv]


def _owner_ids() -> tuple[int, int] | None:
    """(uid, gid) of the ``postgres`` user when this process is root, else None (the cluster is ours)."""
    if os.geteuid() != 0:
        return None
    import pwd

    try:
        entry = pwd.getpwnam("postgres")
    except KeyError:
        raise ServerError("running as root needs the postgres user (from Debian's postgresql package) to own "
                          "the cluster") from None
    return entry.pw_uid, entry.pw_gid


def _run(argv: list[str], what: str, timeout: float = START_TIMEOUT) -> str:
    try:
        proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as e:
        raise ServerError(f"{what} failed: {e}") from None
    if proc.returncode != 0:
        tail = " ".join((proc.stderr or proc.stdout).strip().splitlines()[-3:])
        raise ServerError(f"{what} failed (exit {proc.returncode}): {tail}")
    return proc.stdout


def _port_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _connect(pg_port: int, password: str, database: str = "postgres"):
    import psycopg2

    return psycopg2.connect(host="127.0.0.1", port=pg_port, user=USER, password=password, dbname=database,
                            connect_timeout=5)


def backend_uri(layout: Layout, pg_port: int) -> str:
    """The SQLAlchemy URI of the cluster's ``mlflow`` database (with the password: keep it out of logs)."""
    return f"postgresql+psycopg2://{USER}:{layout.password.read_text().strip()}@127.0.0.1:{pg_port}/mlflow"


def init_cluster(layout: Layout) -> None:
    """``initdb`` of ``DIR/data`` (once): superuser `USER` with a random password, scram-sha-256 over TCP."""
    owner = _owner_ids()
    layout.root.mkdir(parents=True, exist_ok=True)
    if (layout.data / "PG_VERSION").is_file():
        return
    if not layout.password.is_file():
        layout.password.write_text(secrets.token_urlsafe(24) + "\n")
        layout.password.chmod(0o600)
    layout.data.mkdir(mode=0o700, exist_ok=True)
    pwfile = layout.root / ".initdb-password"
    shutil.copyfile(layout.password, pwfile)
    try:
        for path in (layout.data, pwfile):
            if owner is not None:
                os.chown(path, *owner)
        pwfile.chmod(0o600)
        _run(_as_owner([pg_bin("initdb"), "-D", str(layout.data), "-U", USER, "--pwfile", str(pwfile),
                        "--auth-host=scram-sha-256", "--auth-local=peer", "-E", "UTF8", "--no-locale"]),
             "initdb")
    finally:
        pwfile.unlink(missing_ok=True)


def start_postgres(layout: Layout, pg_port: int) -> None:
    """Start PostgreSQL on 127.0.0.1:`pg_port` (no-op when this cluster already runs) and create ``mlflow``."""
    owner = _owner_ids()
    layout.socket.mkdir(mode=0o700, exist_ok=True)
    if owner is not None:
        os.chown(layout.socket, *owner)
    status = subprocess.run(_as_owner([pg_bin("pg_ctl"), "-D", str(layout.data), "status"]), capture_output=True)
    if status.returncode != 0:
        if not _port_free(pg_port):
            raise ServerError(f"port {pg_port} on 127.0.0.1 is in use; choose another with --pg-port")
        log = layout.root / "postgres.log"
        log.touch()
        if owner is not None:
            os.chown(log, *owner)
        options = f"-c listen_addresses=127.0.0.1 -p {pg_port} -k {layout.socket}"
        _run(_as_owner([pg_bin("pg_ctl"), "-D", str(layout.data), "-l", str(log), "-o", options, "-w", "-t",
                        str(int(START_TIMEOUT)), "start"]), "pg_ctl start")
    password = layout.password.read_text().strip()
    try:
        con = _connect(pg_port, password)
    except ImportError:
        raise ServerError("the PostgreSQL driver is missing: pip install -e '.[postgres]' (psycopg2-binary)") from None
    except Exception as e:  # noqa: BLE001 - psycopg2.OperationalError and friends: one line
        raise ServerError(f"cannot connect to PostgreSQL on 127.0.0.1:{pg_port}: {str(e).strip()}") from None
    try:
        con.autocommit = True
        with con.cursor() as cur:
            cur.execute("SELECT 1 FROM pg_database WHERE datname = 'mlflow'")
            if cur.fetchone() is None:
                cur.execute("CREATE DATABASE mlflow")
    finally:
        con.close()


def _healthy(port: int, host: str = "127.0.0.1") -> bool:
    import requests

    try:
        return requests.get(f"http://{host}:{port}/health", timeout=2).status_code == 200
    except requests.RequestException:
        return False


def start(root: Path, port: int = DEFAULT_PORT, pg_port: int = DEFAULT_PG_PORT, workers: int = 2,
          host: str = "127.0.0.1") -> str:
    """Initialise (once) and start PostgreSQL and the MLflow server; return the tracking URI.

    PostgreSQL always listens on 127.0.0.1 (only the MLflow server talks to it); the MLflow server on `host`
    (on a cluster: the head node's cluster-internal address, never a public one)."""
    layout = Layout(root.expanduser().absolute())
    state = layout.read_state()
    if state and _healthy(int(state.get("port", -1)), state.get("host", "127.0.0.1")):
        return f"http://{state.get('host', '127.0.0.1')}:{state['port']}"
    init_cluster(layout)
    start_postgres(layout, pg_port)
    if not _port_free(port):
        raise ServerError(f"port {port} on 127.0.0.1 is in use; choose another with --port")
    layout.artifacts.mkdir(parents=True, exist_ok=True)
    mlflow = Path(sys.executable).parent / "mlflow"
    configure_environment()  # telemetry off (the server inherits it)
    env = {**os.environ, "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false",
           "MLFLOW_BACKEND_STORE_URI": backend_uri(layout, pg_port)}  # not on the command line (ps shows it)
    log = open(layout.root / "mlflow.log", "ab")
    try:
        server = subprocess.Popen(
            [str(mlflow if mlflow.is_file() else "mlflow"), "server", "--host", host, "--port", str(port),
             "--artifacts-destination", str(layout.artifacts), "--workers", str(workers)],
            cwd=layout.root, env=env, stdout=log, stderr=log, stdin=subprocess.DEVNULL, start_new_session=True)
    finally:
        log.close()
    layout.state.write_text(json.dumps({"host": host, "port": port, "pg_port": pg_port, "pid": server.pid}) + "\n")
    deadline = time.monotonic() + START_TIMEOUT
    while time.monotonic() < deadline:
        if _healthy(port, host):
            return f"http://{host}:{port}"
        if server.poll() is not None:
            raise ServerError(f"mlflow server exited with status {server.returncode}; see {layout.root / 'mlflow.log'}")
        time.sleep(0.5)
    raise ServerError(f"mlflow server gave no /health within {START_TIMEOUT:g} s; see {layout.root / 'mlflow.log'}")


def stop(root: Path) -> None:
    """Stop the MLflow server (its process group) and PostgreSQL of the folder `root`."""
    layout = Layout(root.expanduser().absolute())
    pid = layout.read_state().get("pid")
    if pid:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(int(pid), signal.SIGTERM)
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline:
                os.killpg(int(pid), 0)
                time.sleep(0.2)
            os.killpg(int(pid), signal.SIGKILL)
    if (layout.data / "PG_VERSION").is_file():
        subprocess.run(_as_owner([pg_bin("pg_ctl"), "-D", str(layout.data), "-m", "fast", "-w", "stop"]),
                       capture_output=True)
    layout.state.unlink(missing_ok=True)


def status(root: Path) -> str | None:
    """The tracking URI of the MLflow server of folder `root` when it answers, else None."""
    state = Layout(root.expanduser().absolute()).read_state()
    up = bool(state) and _healthy(int(state.get("port", -1)), state.get("host", "127.0.0.1"))
    return f"http://{state['host']}:{state['port']}" if up else None
