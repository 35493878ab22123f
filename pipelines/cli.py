"""The command-line shell every entry point shares (train, report, reproduce, ui, pg_server).

* `run` calls an entry point's main and returns its exit status: a user's mistake (`qpp.errors.QppError`, a
  Hydra composition or override error, a config file that is not valid YAML) is one ``error: ...`` line on
  stderr and exit status 2, never a traceback; Ctrl-C is 130;
* `user_errors` does the same inside a Hydra task function (Hydra would otherwise log a traceback);
* `main_block` is what ``if __name__ == "__main__":`` of an entry point runs;
* `config_path` is where Hydra finds the configs: the app's conf/ in a checkout, else the copy installed as
  the package ``pipelines.conf`` (``pkg://``); `conf_dir` is that folder, for code that reads the files;
* `register_configs` registers the schemas and qpp's sweeper with Hydra, once, before Hydra composes;
* `configure` gives the library its environment (MLflow's telemetry off) and the default store, `default_store`
  (what ``tracking.uri: null`` means): `run` calls it first, before MLflow is imported.

Nothing here runs at import.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from importlib.resources import files
from pathlib import Path
from typing import Any

from qpp.console import error_text, say
from qpp.errors import EXIT_USER_ERROR, QppError

CONF_PACKAGE = "pipelines.conf"
"""The installed copy of conf/ (pyproject.toml maps conf/ to this package)."""

CHECKOUT_CONF = Path(__file__).resolve().parent.parent / "conf"
"""conf/ of a checkout (an editable install, or ``python -m`` from the project root)."""

INTERRUPTED = 130


def checkout_root() -> Path | None:
    """The root of the checkout that holds conf/, or None for an installed qpp."""
    return CHECKOUT_CONF.parent if (CHECKOUT_CONF / "config.yaml").is_file() else None


def config_path() -> str:
    """Hydra's ``config_path``: conf/ of the checkout when it is there, else ``pkg://pipelines.conf``."""
    return str(CHECKOUT_CONF) if checkout_root() is not None else f"pkg://{CONF_PACKAGE}"


def conf_dir() -> Path:
    """The folder of the configs that `config_path` names."""
    return CHECKOUT_CONF if checkout_root() is not None else Path(str(files(CONF_PACKAGE)))


def default_store() -> Path:
    """The embedded SQLite store that ``tracking.uri: null`` means: ``mlflow.db`` at the checkout's root (an
    installed qpp: in the current folder), with its artifacts in ``mlartifacts/`` beside it."""
    return (checkout_root() or Path.cwd()) / "mlflow.db"


def configure() -> None:
    """`qpp.tracking.configure_environment` with `default_store` as the default store (worker processes inherit
    both). Idempotent; a user's own environment variables win."""
    from qpp.tracking import configure_environment

    configure_environment(default_store=default_store())


def register_configs() -> None:
    """The config schemas (`qpp.config.register_configs`), hydra/sweeper=qpp's class, and qpp's joblib launcher
    (`hydra_plugins.qpp_sweeper.launcher`) as ``hydra/launcher=joblib``, registered with Hydra.

    An editable install hides qpp's plugins from Hydra's plugin scan, so they are registered here; the scan runs
    first (`Plugins.instance`): it re-executes the plugin modules, and the sweeper must subclass the
    `BasicSweeper` that results; the joblib launcher's config, which the scan stores, is then replaced by
    qpp's (the same keys). Idempotent."""
    from hydra.core.config_store import ConfigStore
    from hydra.core.plugins import Plugins

    from qpp.config import register_configs as register_schemas

    register_schemas()
    plugins = Plugins.instance()
    from hydra_plugins.qpp_sweeper import QppSweeper
    from hydra_plugins.qpp_sweeper.launcher import QppLauncher, QppLauncherConf

    plugins.register(QppSweeper)
    plugins.register(QppLauncher)
    ConfigStore.instance().store(group="hydra/launcher", name="joblib", node=QppLauncherConf, provider="qpp")


def take_credentials() -> None:
    """A password on the command line never reaches Hydra's config or files (`qpp.tracking.take_credentials`):
    moved into the environment before Hydra parses the command line, or one line and SystemExit 2 when it cannot
    be."""
    from qpp.tracking import TrackingError
    from qpp.tracking import take_credentials as take

    try:
        sys.argv[1:] = take(sys.argv[1:])
    except TrackingError as e:
        exit_user_error(e)


def take_flags(names: Sequence[str]) -> bool:
    """Whether any of the flags `names` is on the command line; they are removed from it (Hydra refuses them)."""
    found = any(a in names for a in sys.argv[1:])
    sys.argv[1:] = [a for a in sys.argv[1:] if a not in names]
    return found


def exit_code(e: SystemExit) -> int:
    return e.code if isinstance(e.code, int) else (0 if e.code is None else 1)


def exit_user_error(e: BaseException) -> None:
    """One ``error: ...`` line for `e`, then SystemExit with its exit status (a QppError's, else 2)."""
    say(f"error: {error_text(e)}")
    raise SystemExit(getattr(e, "exit_code", EXIT_USER_ERROR)) from None


@contextmanager
def user_errors() -> Iterator[None]:
    """Within the block a QppError is `exit_user_error` (one line, SystemExit 2): inside a Hydra task function,
    where Hydra would log a traceback."""
    try:
        yield
    except QppError as e:
        exit_user_error(e)


def run(main: Callable[[], Any], *, hydra_message: Callable[[BaseException], str] | None = None,
        interrupted: Callable[[KeyboardInterrupt], int] | None = None,
        os_error: Callable[[OSError], int | None] | None = None,
        status: Callable[[], int] | None = None, cleanup: Callable[[], None] | None = None) -> int:
    """Call `main` and return the exit status: its int return, or ``status()`` after it, else 0; SystemExit's code.

    A QppError: one line, 2. Ctrl-C: ``interrupted(e)`` (default: one line, 130). With `hydra_message` (a Hydra
    app, run with HYDRA_FULL_ERROR=1 so that Hydra re-raises instead of printing its own report) a Hydra
    composition or override error or a YAML error is one line (`hydra_message`, `yaml_message`), 2; an OSError
    is ``os_error(e)`` unless that is None. A user's own HYDRA_FULL_ERROR asks for Hydra's tracebacks: those
    are then re-raised. `cleanup` runs last, whatever happened."""
    configure()
    user_full_error = os.environ.get("HYDRA_FULL_ERROR")
    if hydra_message is not None and user_full_error is None:
        os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra re-raises, and this function prints one line
    from omegaconf.errors import OmegaConfBaseException

    try:
        code = main()
    except SystemExit as e:
        return exit_code(e)
    except KeyboardInterrupt as e:
        if interrupted is not None:
            return interrupted(e)
        say("error: interrupted")
        return INTERRUPTED
    except QppError as e:
        say(f"error: {error_text(e)}")
        return e.exit_code
    except (OmegaConfBaseException, *_hydra_errors()) as e:
        if hydra_message is None or user_full_error is not None:
            raise
        say(f"error: {hydra_message(e)}")
        return EXIT_USER_ERROR
    except OSError as e:
        code = os_error(e) if os_error is not None and user_full_error is None else None
        if code is None:
            raise
        return code
    except Exception as e:
        import yaml

        if not isinstance(e, yaml.YAMLError) or hydra_message is None or user_full_error is not None:
            raise
        say(f"error: {yaml_message(e)}")  # a config file Hydra loads (a user's conf/map/mine.yaml) is not YAML
        return EXIT_USER_ERROR
    finally:
        if cleanup is not None:
            cleanup()
        if hydra_message is not None and user_full_error is None:
            os.environ.pop("HYDRA_FULL_ERROR", None)
    if isinstance(code, int):
        return code
    return status() if status is not None else 0


def _hydra_errors() -> tuple[type[BaseException], ...]:
    from hydra.errors import ConfigCompositionException, OverrideParseException

    return ConfigCompositionException, OverrideParseException


def hydra_message(e: BaseException) -> str:
    """One line for a Hydra composition or override error of the training config (unknown preset or map, wrong
    type, a typo of a schema key: the key it means)."""
    from hydra.errors import MissingConfigException
    from omegaconf.errors import OmegaConfBaseException

    from qpp.config import unknown_key_message

    lines = [line.strip() for line in str(e).strip().splitlines() if line.strip()]
    typo = re.match(r"Could not override '([^']+)'", lines[0]) if lines else None
    if typo is not None:  # Hydra suggests +key=..., which would add the typo: name the schema's key instead
        message = unknown_key_message(typo.group(1))
        if message is not None:
            return message
    if isinstance(e, MissingConfigException):
        first = lines[0] if lines else type(e).__name__  # the rest lists options and the search path
        tuned = re.search(r"'algorithm/(tuned_\w+)'", first)
        if tuned is not None:  # a tuning's output (conf/algorithm/tuned_*.yaml) not written yet
            first += (f"; {tuned.group(1)} is written by `python -m pipelines.tune --presets "
                      f"{tuned.group(1).removeprefix('tuned_')}` (make study-full runs it)")
        elif e.options:
            first += "; available: " + ", ".join(sorted(o for o in e.options if not o.endswith("_schema")))
    else:
        first = " ".join(lines) or type(e).__name__
    cause = e.__cause__
    if isinstance(cause, OmegaConfBaseException):
        first += ": " + str(cause).strip().splitlines()[0]
    return error_text(first)


def plain_hydra_message(e: BaseException) -> str:
    """One line for any Hydra error: its lines joined."""
    lines = [line.strip() for line in str(e).strip().splitlines() if line.strip()]
    return (" ".join(lines) or type(e).__name__)[:2000]


def yaml_message(e: Exception) -> str:
    """One line ``FILE:LINE:COL: invalid YAML: problem (context at LINE:COL)`` for a YAML error (1-based)."""
    mark = getattr(e, "problem_mark", None) or getattr(e, "context_mark", None)
    problem = getattr(e, "problem", None) or str(e)
    where = f"{mark.name}:{mark.line + 1}:{mark.column + 1}" if mark is not None else "config file"
    text = f"{where}: invalid YAML: {problem}"
    context, cmark = getattr(e, "context", None), getattr(e, "context_mark", None)
    if context and cmark is not None and cmark is not mark:
        text += f" ({context} at {cmark.line + 1}:{cmark.column + 1}; check the indentation)"
    return error_text(text)


def main_block(cli: Callable[[], int]) -> None:
    """``if __name__ == "__main__":`` of an entry point: exit with ``cli()``'s status.

    The interpreter's shutdown then skips a cyclic-GC walk over every library (~0.5 s): `gc.freeze` first."""
    code = cli()
    import gc

    gc.freeze()
    sys.exit(code)
