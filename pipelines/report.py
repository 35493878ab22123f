"""Report stage: the runs in the MLflow store -> ``reports/REPORT.md``, ``reports/figures/``, ``reports/tables/``.

    python -m pipelines.report                      # writes outputs/report/<time>/ and prints the path
    python -m pipelines.report report.out=reports   # replaces the committed reports/ (make reproduce, make report)
    python -m pipelines.report report.experiments=[table1,table2] report.out=/tmp/rep tracking.uri=sqlite:////abs/mlflow.db

The comparisons are declared in conf/report/comparisons/ (docs/comparisons.md), listed in conf/report.yaml and
composed here by Hydra; an experiment that none names gets the default comparison against ``report.baseline``:

    python -m pipelines.report report.experiments=[table1_alpha] report.baseline=q_pathnum

``report.out`` must be a folder the report owns (new, empty, or a previous report's); a report that would lose
sections of the one it replaces is refused unless ``report.force=true``.

`qpp.report.build_report` is the pure function (tests call it directly); `main` is the thin ``@hydra.main``
task function over it; `cli` turns user mistakes (an empty store, an experiment without runs, an
unwritable output folder, a bad override) into one ``error: ...`` line and exit status 2. The report gets the
configs' folder as an argument (`build_report`'s `conf_dir`: declared variants, whether an experiment has a
config), found here (`pipelines.cli.conf_dir`: the checkout's conf/ or the installed copy), never looks for it.
"""

from __future__ import annotations

import shlex
import shutil
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, ListConfig

from pipelines import cli as shell


def _experiments(value) -> list[str] | None:
    if value is None:
        return None
    if isinstance(value, (ListConfig, list, tuple)):
        return [str(v) for v in value]
    return [v for v in str(value).replace(",", " ").split() if v]


@hydra.main(version_base="1.3", config_path=shell.config_path(), config_name="report")
def main(cfg: DictConfig) -> None:
    """Hydra task function: one `build_report` call; a ReportError is one line and exit status 2."""
    from qpp import tracking
    from qpp.config import ConfigError
    from qpp.config.bounds import REPORT_BOUNDS, check_bounds
    from qpp.console import say
    from qpp.errors import QppError
    from qpp.report import ReportError, build_report
    from qpp.report.compare import declared

    hc = HydraConfig.get()
    command = tracking.scrub(shlex.join(["python", "-m", "pipelines.report", *hc.overrides.task]))
    r = cfg.report
    fresh = r.get("out") is None  # this run's own folder, outputs/report/<time>/ (Hydra made it)
    out = Path(hc.runtime.output_dir if fresh else str(r.out)).expanduser().absolute()
    try:
        check_bounds(cfg, REPORT_BOUNDS, ConfigError)  # report.bootstrap, report.seed: before any work
        uri = tracking.resolve_uri(cfg.tracking.get("uri"))
        report = build_report(uri, out, experiments=_experiments(r.get("experiments")), bootstrap=int(r.bootstrap),
                              seed=int(r.seed), command=command, force=bool(r.get("force", False)), owned=fresh,
                              conf_dir=shell.conf_dir(), comparisons=declared(r), baseline=r.get("baseline"))
    except (ReportError, QppError) as e:
        if fresh:
            shutil.rmtree(out, ignore_errors=True)  # no half-made report folder
        shell.exit_user_error(e)
    for line in report.refusals:
        say(f"refused: {line}")
    missing = f"; partial, missing or incomplete: {', '.join(report.missing)}" if report.missing else ""
    say(f"report: {report.path} ({len(report.figures)} figures, {len(report.tables)} tables{missing})")


def cli() -> int:
    """``python -m pipelines.report``: Hydra's main, with user mistakes as one line and exit status 2."""
    from qpp.config import register_configs
    from qpp.errors import QppError

    shell.take_credentials()
    try:
        check_bound_overrides(sys.argv[1:])
    except QppError as e:
        shell.exit_user_error(e)
    register_configs()  # the report's schema (qpp.config.report), which conf/report.yaml composes
    return shell.run(main, hydra_message=shell.plain_hydra_message)


def check_bound_overrides(argv: list[str]) -> None:
    """A bounded report key given on the command line (``report.bootstrap=nan``) checked against its bound before
    Hydra merges it: the schema's int type would otherwise refuse a non-integer with a line that names no bound."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from qpp.config import ConfigError
    from qpp.config.bounds import REPORT_BOUNDS, check_bound

    parser = OverridesParser.create()
    for arg in argv:
        key = arg.lstrip("+~").partition("=")[0]
        if key not in REPORT_BOUNDS or "=" not in arg:
            continue
        try:
            value = parser.parse_override(arg).value()
        except Exception:  # noqa: BLE001 - not an override Hydra can parse: Hydra's own error says so
            continue
        check_bound(key, value, REPORT_BOUNDS[key], ConfigError)


if __name__ == "__main__":
    from pipelines.report import cli as _cli

    shell.main_block(_cli)
