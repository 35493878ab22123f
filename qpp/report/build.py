"""`build_report`: runs (an MLflow store or a runs frame) -> ``<out>/REPORT.md``, ``figures/``, ``tables/``.

The pure function the CLI (`pipelines.report`) and the tests call. It reads the runs, builds every section
(`SECTIONS`, each a function of the `Context`), and writes the report atomically: everything goes into a
temporary folder beside ``<out>`` that then replaces ``<out>`` (files in ``<out>`` that the report does not
make are carried over), so an error never leaves a half-written report. User-facing failures (empty store,
missing experiment, unwritable folder) raise `ReportError` with one line.
"""

from __future__ import annotations

import datetime as _dt
import logging
import os
import shutil
import tempfile
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlparse, urlunparse

import pandas as pd

from qpp.report import figures
from qpp.report.core import CONF_DIR, Context, Section
from qpp.report.load import ReportError, Store, check_store, load_runs, metric, normalize
from qpp.report.md import esc, esc_prose, slug, table
from qpp.report.owner import MARKER, check_owner, going, marker_text
from qpp.report.readings import READINGS, run_values
from qpp.report.beyond import beyond_section
from qpp.report.generalisation import generalisation_section
from qpp.report.robust import criteria_section, design_breaks_section, readings_section, table4_family_section
from qpp.report.studies import movingai_section, scaling_section
from qpp.report.tables import ablation_section, baselines_section, maps_section, paper_sections
from qpp.report.variants import OTHER, REFUSED, select as select_variants

__all__ = ["OWNED", "Report", "SECTIONS", "build_report", "safe_uri"]

log = logging.getLogger("qpp.report")

SECTIONS: list[Callable[[Context], Section]] = [
    maps_section, *paper_sections(), criteria_section, table4_family_section, readings_section, ablation_section,
    baselines_section, movingai_section, scaling_section, design_breaks_section,
    beyond_section, generalisation_section,
]
"""The report's sections, in order."""

OWNED = ("REPORT.md", "figures", "tables", MARKER)
"""What the report writes in ``<out>``; anything else there is kept."""

EXPECTED_METRICS = ("converged", "optimal_length", "path_optimal", "train_seconds", "env_steps",
                    "q_updates", "n_episodes")
"""Summary metrics every FINISHED run of the current schema has; the others (episodes_to_convergence,
path_length, path_over_optimal) are absent by design when a run is censored or its greedy path misses the goal."""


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


def safe_uri(uri: str | None) -> str:
    """`uri` without user, password or query (which may carry a token)."""
    if not uri:
        return "(none: built from a runs frame)"
    parsed = urlparse(uri)
    if parsed.scheme in ("http", "https", "postgresql", "mysql", "mssql") or "@" in parsed.netloc:
        host = parsed.hostname or ""
        if parsed.port:
            host += f":{parsed.port}"
        return urlunparse((parsed.scheme, host, parsed.path, "", "", ""))
    return uri.split("?", 1)[0]


def _selection(experiments: Sequence[str] | str | None) -> list[str] | None:
    if experiments is None:
        return None
    if isinstance(experiments, str):
        experiments = [e for e in experiments.replace(",", " ").split()]
    names = [str(e).strip() for e in experiments if str(e).strip()]
    return names or None


def _counts(runs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for name, part in runs.groupby("experiment", sort=True):
        ex = part["excluded"]
        used = part[part["used"]]
        rows.append({
            "experiment": name, "mlflow": ", ".join(sorted(part["mlflow_experiment"].astype(str).unique())),
            "used": int(part["used"].sum()), "FAILED": int((ex == "FAILED").sum()),
            "KILLED": int((ex == "KILLED").sum()), "RUNNING": int((ex == "RUNNING").sum()),
            "superseded": int((ex == "superseded").sum()),
            "variants": int(ex.isin([OTHER, REFUSED]).sum()),
            "other": int((~ex.isin(["", "FAILED", "KILLED", "RUNNING", "superseded", OTHER, REFUSED])).sum()),
            "presets": ", ".join(f"{p} ({n})" for p, n in used["preset"].value_counts().sort_index().items()),
        })
    return pd.DataFrame(rows)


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


def _header(ctx: Context, counts: pd.DataFrame, command: str, uri: str | None, commit: str, date: str,
            sections: list[Section]) -> list[str]:
    shown = counts if ctx.selected is None else counts[counts["experiment"].isin(ctx.selected)]
    rows = [[esc(r.experiment), esc(r.mlflow), str(r.used), str(r.FAILED), str(r.KILLED), str(r.RUNNING),
             str(r.superseded), str(r.variants), esc(r.presets) or "–"] for r in shown.itertuples()]
    lines = [
        "# Reproduction report: Chen & Wang, path planning with improved Q-learning",
        "",
        "Generated file; do not edit. Regenerate with the command below.",
        "",
        f"- Command: `{command.replace('`', chr(39))}`",
        f"- Code: commit `{commit}`",
        f"- MLflow tracking URI: `{safe_uri(uri).replace('`', chr(39))}`",
        f"- Date: {date}",
        f"- Experiments: {'all in the store' if ctx.selected is None else esc(', '.join(ctx.selected))}; "
        f"bootstrap {ctx.n_boot} resamples, seed {ctx.seed}",
        "",
        "Runs per experiment: only FINISHED runs are used; FAILED, KILLED and RUNNING runs are excluded and "
        "counted, and so is a superseded run (tagged qpp.superseded\\_by after a rerun, or an older FINISHED run "
        "of the same experiment, preset, map, scenario, variant and seed as a newer one). Per experiment, preset "
        "and map one variant (config but the seed) is used, the experiment's declared one; FINISHED runs of "
        "other variants are counted under \"other variants\" and shown apart in their section.",
        "",
        table(["experiment", "MLflow experiment", "used (FINISHED)", "FAILED", "KILLED", "RUNNING", "superseded",
               "other variants", "presets (used runs)"], rows, ["l", "l", "r", "r", "r", "r", "r", "r", "l"]),
        "",
    ]
    other = shown["other"].sum() if len(shown) else 0
    if other:
        lines += [f"{int(other)} more runs with another status (e.g. SCHEDULED) are excluded.", ""]
    missing = [s for s in sections if s.status not in ("ok", "not selected")]
    if missing:
        lines += ["**Partial report.** Missing or incomplete: " +
                  "; ".join(f"{esc(s.title)} ({s.status})" for s in missing) + ".", ""]
    skipped = [s for s in sections if s.status == "not selected"]
    if skipped:
        lines += ["Not in this report (report.experiments): " + "; ".join(esc(s.title) for s in skipped) + ".", ""]
    notes = _data_notes(ctx.used)
    if notes:
        lines += ["Data notes: " + " ".join(notes), ""]
    return lines


def _data_notes(used: pd.DataFrame) -> list[str]:
    notes = []
    for name in EXPECTED_METRICS:
        lacking = metric(used, name).isna()
        if lacking.any():
            by = ", ".join(f"{esc(e)} ({n})" for e, n in used.loc[lacking, "experiment"].value_counts().items())
            notes.append(f"{int(lacking.sum())} used runs lack metric {esc(name)} (an older schema?): {by}; counted "
                         "as missing where it is used.")
    return notes


def _headline(sections: list[Section]) -> list[str]:
    lines = ["## Headline: the paper's four tables, paper versus ours", ""]
    for s in sections:
        if s.key.startswith("table"):
            lines.append(f"- {s.headline}" if s.headline else f"- {esc(s.title.split(':')[0])}: {s.status}.")
    return lines + [""]


def _readings(ctx: Context) -> list[str]:
    lines = ["## Deviations and readings", "",
             "Every choice of SPEC (and of the code) that the numbers above depend on. \"Ours\" marks a choice the "
             "paper leaves open; the others read an ambiguous or misprinted passage.", ""]
    for r in READINGS:
        lines.append(f"- **{esc(r.topic)}**{' (ours)' if r.ours else ''}: {esc_prose(r.text)} ({esc(r.where)})")
    values = run_values(ctx.used)
    if values:
        lines += ["", "Values of the deciding config keys in the runs used:", ""]
        lines += [f"- {esc(label)}: {esc(text)}" for label, text in values]
    return lines + [""]


def _run_section(fn: Callable[[Context], Section], ctx: Context) -> Section:
    try:
        return fn(ctx)
    except Exception as e:  # noqa: BLE001 - one broken section must not lose the others; it says so
        name = getattr(fn, "__name__", "section")
        log.exception("report section %s failed", name)
        return Section(name, name, f"## {esc(name)}\n\n**Could not be built:** {esc(type(e).__name__)}: "
                       f"{esc(str(e)[:300])}\n", status="failed")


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


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomically(out: Path, fill: Callable[[Path], Any]) -> Any:
    """Call ``fill(tmp)`` on a temporary folder beside `out`, then put it in place of `out`.

    Files in an existing `out` that are not in OWNED are copied over first. OSError -> ReportError (one
    line); on any error the temporary folder is removed and `out` is left as it was.
    """
    out = Path(out).absolute()
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        if out.exists() and not out.is_dir():
            raise ReportError(f"cannot write the report to {out}: it exists and is not a folder")
        tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    except OSError as e:
        raise ReportError(f"cannot write the report to {out}: {e.strerror or e}") from None
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        result = fill(tmp)
        if out.exists():
            for item in out.iterdir():
                if item.name in OWNED:
                    continue
                if item.is_dir() and not item.is_symlink():
                    shutil.copytree(item, tmp / item.name, symlinks=True)
                else:
                    shutil.copy2(item, tmp / item.name, follow_symlinks=False)
            trash = out.parent / f".{out.name}.old-{uuid.uuid4().hex[:8]}"
            os.rename(out, trash)
            try:
                os.rename(tmp, out)
            except OSError:
                os.rename(trash, out)
                raise
            shutil.rmtree(trash, ignore_errors=True)
        else:
            os.rename(tmp, out)
        return result
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        raise ReportError(f"cannot write the report to {out}: {e.strerror or e}") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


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
) -> Report:
    """Write the report of the runs in `source` into `out_dir`; return what was written.

    `source` is a tracking URI, or a runs frame in the columns of ``mlflow.search_runs`` (or `load_runs`),
    in which case `tracking_uri` (optional) is where series and artifacts are fetched from. `experiments`
    limits the report to those experiments (None: all in the store); `bootstrap` and `seed` set the
    bootstrap intervals. Raises `ReportError` for an empty store, a requested experiment without runs, an
    unwritable output folder, a folder the report does not own (`qpp.report.owner.check_owner`; `owned`: the
    caller made it for this report), or one holding a report with sections that this one would lose (unless
    `force`).
    """
    from qpp import tracking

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
    selection = select_variants(runs, CONF_DIR) if not runs.empty else None
    _check_selection(runs, selected, f"the MLflow store at {safe_uri(uri)}" if not isinstance(source, pd.DataFrame)
                     else "the given runs frame")
    store = Store(uri) if uri else None
    try:
        ctx = Context(runs=runs, selected=selected, store=store, n_boot=int(bootstrap), seed=int(seed),
                      selection=selection)
        sections = [_run_section(fn, ctx) for fn in SECTIONS]
        counts = _counts(runs)
        date = (now or _dt.datetime.now(_dt.timezone.utc)).strftime("%Y-%m-%d %H:%M UTC")
        cmd = command or "python -m pipelines.report"
        parts = _header(ctx, counts, cmd, uri, tracking.git_commit(), date, sections)
        parts += _headline(sections)
        for s in sections:
            parts += [s.markdown.rstrip("\n"), ""]
        parts += _readings(ctx)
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
