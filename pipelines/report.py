"""Report stage: the runs in the MLflow store -> ``reports/REPORT.md``, ``reports/figures/``, ``reports/tables/``.

    python -m pipelines.report                      # writes outputs/report/<time>/ and prints the path
    python -m pipelines.report report.out=reports   # replaces the committed reports/ (make reproduce, make report)
    python -m pipelines.report report.experiments=[table1,table2] report.out=/tmp/rep tracking.uri=sqlite:////abs/mlflow.db

``report.out`` must be a folder the report owns (new, empty, or a previous report's); a report that would lose
sections of the one it replaces is refused unless ``report.force=true``.

`qpp.report.build_report` is the pure function (tests call it directly); `main` is the thin ``@hydra.main``
task function over it; `cli` turns user mistakes (an empty store, an experiment without runs, an
unwritable output folder, a bad override) into one ``error: ...`` line and exit status 2.
"""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import shlex  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import hydra  # noqa: E402
from hydra.core.hydra_config import HydraConfig  # noqa: E402
from omegaconf import DictConfig, ListConfig  # noqa: E402
from omegaconf.errors import OmegaConfBaseException  # noqa: E402

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
"""The project's conf/ folder, absolute (as in pipelines.train: a module-relative "../conf" would be looked up
as a Python package when the task function is imported as pipelines.report); the report gets it as an argument
(`build_report`'s `conf_dir`: declared variants, whether an experiment has a config), never looks for it."""


def _say(message: str) -> None:
    sys.stderr.write(message.rstrip("\n") + "\n")
    sys.stderr.flush()


def _experiments(value) -> list[str] | None:
    if value is None:
        return None
    if isinstance(value, (ListConfig, list, tuple)):
        return [str(v) for v in value]
    return [v for v in str(value).replace(",", " ").split() if v]


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="report")
def main(cfg: DictConfig) -> None:
    """Hydra task function: one `build_report` call; a ReportError is one line and exit status 2."""
    from qpp import tracking
    from qpp.report import ReportError, build_report

    hc = HydraConfig.get()
    command = tracking.scrub(shlex.join(["python", "-m", "pipelines.report", *hc.overrides.task]))
    r = cfg.report
    fresh = r.get("out") is None  # this run's own folder, outputs/report/<time>/ (Hydra made it)
    out = Path(hc.runtime.output_dir if fresh else str(r.out)).expanduser().absolute()
    try:
        uri = tracking.resolve_uri(cfg.tracking.get("uri"))
        report = build_report(uri, out, experiments=_experiments(r.get("experiments")), bootstrap=int(r.bootstrap),
                              seed=int(r.seed), command=command, force=bool(r.get("force", False)), owned=fresh,
                              conf_dir=CONF_DIR)
    except (ReportError, tracking.TrackingError) as e:
        _say(f"error: {e}")
        if fresh:
            shutil.rmtree(out, ignore_errors=True)  # no half-made report folder
        sys.exit(2)
    for line in report.refusals:
        _say(f"refused: {line}")
    missing = f"; partial, missing or incomplete: {', '.join(report.missing)}" if report.missing else ""
    _say(f"report: {report.path} ({len(report.figures)} figures, {len(report.tables)} tables{missing})")


def cli() -> int:
    """``python -m pipelines.report``: Hydra's main, with user mistakes as one line and exit status 2."""
    from hydra.errors import ConfigCompositionException, OverrideParseException

    from qpp import tracking

    sys.argv[1:] = tracking.take_credentials(sys.argv[1:])  # a password never reaches Hydra's config or files
    user_full_error = os.environ.get("HYDRA_FULL_ERROR")
    if user_full_error is None:
        os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra re-raises, and this function prints one line
    try:
        main()
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except KeyboardInterrupt:
        _say("error: interrupted")
        return 130
    except (ConfigCompositionException, OverrideParseException, OmegaConfBaseException) as e:
        if user_full_error is not None:
            raise
        lines = [line.strip() for line in str(e).strip().splitlines() if line.strip()]
        _say("error: " + (" ".join(lines) or type(e).__name__)[:2000])
        return 2
    finally:
        if user_full_error is None:
            os.environ.pop("HYDRA_FULL_ERROR", None)
    return 0


if __name__ == "__main__":
    from pipelines.report import cli as _cli

    code = _cli()
    import gc

    gc.freeze()  # exiting: the interpreter's shutdown then skips a cyclic-GC walk over every library (~0.5 s)
    sys.exit(code)
