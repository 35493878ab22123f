"""`build_report`: runs (an MLflow store or a runs frame) -> ``<out>/REPORT.md``, ``figures/``, ``tables/``.

The pure function the CLI (`pipelines.report`) and the tests call. It reads the runs, builds a section per
comparison (`qpp.report.compare.plan`: the declared ones in order, drawn by their renderer of
`qpp.report.sections.RENDERERS` or by the engine, then a default comparison per experiment no declaration
names), puts the title, the headline, the contents, the metadata and the deviations around them
(`qpp.report.page`), and writes the report atomically
(`qpp.report.owner.write_atomically`), so an error never leaves a half-written report. User-facing failures
(empty store, missing experiment, unwritable folder) raise `ReportError` with one line.
"""

from __future__ import annotations

import datetime as _dt
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from qpp.report import figures
from qpp.report.compare.declare import Comparison, plan, read_declarations
from qpp.report.compare.section import comparison_section, extras
from qpp.report.context import Context, Section
from qpp.report.load import ReportError, Store, check_store, load_runs
from qpp.report.md import esc, slug
from qpp.report.owner import MARKER, check_owner, going, marker_text, recover, write_atomically
from qpp.report.page import contents, deviations, header, headline, run_counts, safe_uri, title
from qpp.report.runs import normalize
from qpp.report.sections import ONE_VARIANT, RENDERERS
from qpp.report.sections.tuning import tuning_experiments, tuning_section
from qpp.report.variants import SINGLE, select as select_variants

__all__ = ["Report", "build_report", "find_conf"]

log = logging.getLogger("qpp.report")


def find_conf() -> Path | None:
    """The conf/ folder of the checkout that holds this package, else None: where `build_report` reads the declared
    comparisons from when its caller gives neither them nor a conf/ folder (tests, notebooks)."""
    here = Path(__file__).resolve().parents[2] / "conf"
    return here if (here / "report.yaml").is_file() else None


@dataclass
class Report:
    """What `build_report` wrote."""

    out: Path
    markdown: str
    sections: list[Section]
    figures: list[Path] = field(default_factory=list)
    tables: list[Path] = field(default_factory=list)
    counts: pd.DataFrame | None = None
    """Runs per experiment and status (the header's table)."""

    @property
    def path(self) -> Path:
        return self.out / "REPORT.md"

    @property
    def refusals(self) -> list[str]:
        """One line per section that refused its runs because they mix configs."""
        return [s.refusal for s in self.sections if s.status == "refused" and s.refusal]

    @property
    def missing(self) -> list[str]:
        """Sections of selected (or all) experiments that are missing or incomplete."""
        return [s.key for s in self.sections if s.status not in ("ok", "not selected")]


def _selection(experiments: Sequence[str] | str | None) -> list[str] | None:
    if experiments is None:
        return None
    if isinstance(experiments, str):
        experiments = [e for e in experiments.replace(",", " ").split()]
    names = [str(e).strip() for e in experiments if str(e).strip()]
    return names or None


def _check_selection(runs: pd.DataFrame, selected: list[str] | None, where: str) -> None:
    found = sorted(runs["experiment"].unique())
    if runs.empty:
        raise ReportError(f"no runs in {where}; train first, e.g. "
                          "python -m pipelines.train -m experiment=table1")
    if selected is not None:
        absent = [e for e in selected if e not in found]
        if absent:
            raise ReportError(f"no runs of experiment {', '.join(absent)} in {where} "
                              f"(it has: {', '.join(found)}); run python -m pipelines.train -m experiment="
                              f"{absent[0]}, or choose report.experiments from those")
        idle = [e for e in selected if not runs[(runs["experiment"] == e) & runs["used"]].shape[0]]
        if idle:
            raise ReportError(f"experiment {', '.join(idle)} has no FINISHED runs in {where} "
                              "(only FAILED, KILLED, RUNNING or superseded ones)")
    elif not runs["used"].any():
        raise ReportError(f"no FINISHED runs in {where} "
                          f"({', '.join(f'{n} {s}' for s, n in runs['excluded'].value_counts().items())})")


def _run_section(fn: Callable[[Context], Section], ctx: Context, name: str) -> Section:
    try:
        return fn(ctx)
    except Exception as e:  # noqa: BLE001 - one broken section must not lose the others; it says so
        log.exception("report section %s failed", name)
        return Section(name, name, f"## {esc(name)}\n\n**Could not be built:** {esc(type(e).__name__)}: "
                       f"{esc(str(e)[:300])}\n", status="failed")


def _check_comparisons(comparisons: Sequence[Comparison]) -> None:
    """ReportError naming the comparison and its key when a declaration names an unknown renderer or column."""
    from qpp.report.compare.table import COLUMNS
    from qpp.report.compare.section import FIGURES

    for c in comparisons:
        if c.renderer and c.renderer not in RENDERERS:
            raise ReportError(f"report.comparisons.{c.key}.renderer={c.renderer}: no such renderer (one of: "
                              f"{', '.join(sorted(RENDERERS))}; null draws it with the engine)")
        for key, given, known in (("columns", c.columns, COLUMNS), ("figures", c.figures, FIGURES)):
            bad = [x for x in given if x not in known]
            if bad:
                raise ReportError(f"report.comparisons.{c.key}.{key}: unknown {', '.join(bad)} (one of: "
                                  f"{', '.join(known)})")


def _section(ctx: Context, cmp: Comparison) -> Section:
    """The section of one comparison: its renderer's (with the engine's declared figures and across-maps part
    added) or the engine's own."""
    if cmp.renderer is None:
        return _run_section(lambda c: comparison_section(c, cmp), ctx, cmp.key)
    section = _run_section(lambda c: RENDERERS[cmp.renderer](c, cmp), ctx, cmp.key)
    if section.status == "failed":
        return section
    try:
        return extras(ctx, cmp, section)
    except Exception as e:  # noqa: BLE001 - the renderer's part stands; the engine's part says it failed
        log.exception("the engine's part of comparison %s failed", cmp.key)
        section.markdown += f"\n**The comparison's figures could not be built:** {esc(type(e).__name__)}: " \
                            f"{esc(str(e)[:300])}\n"
        return section


def _write(tmp: Path, markdown: str, sections: list[Section]) -> tuple[list[Path], list[Path]]:
    figs, tabs = [], []
    (tmp / "figures").mkdir()
    (tmp / "tables").mkdir()
    for s in sections:
        for name, fig in s.figures.items():
            figs.append(figures.save(fig, tmp / "figures" / slug(name)))
        for name, frame in s.tables.items():
            path = tmp / "tables" / f"{slug(name)}.csv"
            frame.to_csv(path, index=False)
            tabs.append(path)
    (tmp / "REPORT.md").write_text(markdown, encoding="utf-8")
    (tmp / MARKER).write_text(marker_text(sections), encoding="utf-8")
    return figs, tabs


def build_report(
    source: str | pd.DataFrame,
    out_dir: str | Path,
    *,
    experiments: Sequence[str] | str | None = None,
    bootstrap: int = 10000,
    seed: int = 0,
    tracking_uri: str | None = None,
    command: str | None = None,
    now: _dt.datetime | None = None,
    force: bool = False,
    owned: bool = False,
    conf_dir: str | Path | None = None,
    comparisons: Sequence[Comparison] | None = None,
    baseline: str | None = None,
) -> Report:
    """Write the report of the runs in `source` into `out_dir`; return what was written.

    `source` is a tracking URI, or a runs frame in the columns of ``mlflow.search_runs`` (or `load_runs`),
    in which case `tracking_uri` (optional) is where series and artifacts are fetched from. `experiments`
    limits the report to those experiments (None: all in the store); `bootstrap` and `seed` set the
    bootstrap intervals. Raises `ReportError` for an empty store, a requested experiment without runs, an
    unwritable output folder, a folder the report does not own (`qpp.report.owner.check_owner`; `owned`: the
    caller made it for this report), or one holding a report with sections that this one would lose (unless
    `force`). `conf_dir` is the app's conf/ folder, given by the entry point: the experiments' declared variants
    (`qpp.report.variants.select`, rule 3) and whether an experiment not run has a config; None: neither is
    looked up. `comparisons` are the declared comparisons in report order (`qpp.report.compare.declared` of the
    composed ``report`` node); None: those conf/report.yaml lists, read from `conf_dir` (else from the checkout's
    conf/, `find_conf`; none when there is none). Every experiment of the report that no comparison names gets
    its default comparison, against `baseline` (report.baseline) unless it declares one. Everything else comes
    from the runs (their params, tags, metrics and artifacts).
    """
    from qpp import tracking

    restored = recover(Path(out_dir))  # a report a killed one set aside is back before it is compared
    if restored:
        log.warning(restored)
    if not owned:
        check_owner(Path(out_dir))

    if isinstance(source, pd.DataFrame):
        uri = check_store(tracking_uri) if tracking_uri else None
        frame = source
    else:
        uri = check_store(str(source))
        frame = load_runs(uri)
    selected = _selection(experiments)
    if "status" not in frame.columns and not frame.empty:
        raise ReportError("the runs frame has no 'status' column (expected mlflow.search_runs columns)")
    runs = normalize(frame) if not frame.empty else frame.assign(experiment=[], used=[], excluded=[])
    conf = Path(conf_dir) if conf_dir is not None else None
    if comparisons is None:
        where = conf if conf is not None else find_conf()
        comparisons = read_declarations(where) if where is not None else []
    single = {*SINGLE, *(e for c in comparisons if c.renderer in ONE_VARIANT for e in c.experiments)}
    selection = select_variants(runs, conf, single) if not runs.empty else None
    _check_selection(runs, selected, f"the MLflow store at {safe_uri(uri)}" if not isinstance(source, pd.DataFrame)
                     else "the given runs frame")
    found = sorted(runs["experiment"].unique()) if len(runs) else []
    tuning = [e for e in tuning_experiments(runs) if selected is None or e in selected]  # trials, not training runs
    todo = plan(comparisons, [e for e in found if (selected is None or e in selected) and e not in tuning])
    _check_comparisons(todo)
    store = Store(uri) if uri else None
    try:
        ctx = Context(runs=runs, selected=selected, store=store, n_boot=int(bootstrap), seed=int(seed),
                      selection=selection, conf_dir=conf, baseline=baseline)
        sections = [_section(ctx, cmp) for cmp in todo]
        if tuning:
            sections.append(_run_section(lambda c: tuning_section(c, tuning), ctx, "tuning"))
        counts = run_counts(runs)
        date = (now or _dt.datetime.now(_dt.timezone.utc)).strftime("%Y-%m-%d %H:%M UTC")
        cmd = command or "python -m pipelines.report"
        shown = [s for s in sections if s.status != "not selected"]
        parts = title() + headline(sections) + contents(shown)
        parts += header(ctx, counts, cmd, uri, tracking.git_commit(), date, sections)
        for s in shown:
            parts += [s.markdown.rstrip("\n"), ""]
        parts += deviations(ctx)
        markdown = "\n".join(parts).rstrip("\n") + "\n"
        lost = going(Path(out_dir), sections)
        if lost and not force:
            raise ReportError(f"not replacing the report in {Path(out_dir).absolute()}: it has results that this one "
                              f"would not ({'; '.join(lost)}); write elsewhere (report.out=...), or add "
                              "report.force=true to replace it")
        figs, tabs = write_atomically(Path(out_dir), lambda tmp: _write(tmp, markdown, sections))
    finally:
        if store is not None:
            store.close()
    out = Path(out_dir).absolute()
    return Report(out=out, markdown=markdown, sections=sections,
                  figures=[out / p.relative_to(p.parents[1]) for p in figs],
                  tables=[out / p.relative_to(p.parents[1]) for p in tabs], counts=counts)
