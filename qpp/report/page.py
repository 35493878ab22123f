"""The parts of REPORT.md around the sections, in their order: the title, the headline (the paper's four tables in
one line each, and each comparison's own line), the contents (a link to every section), the metadata (command,
commit, store, runs per experiment) and the closing "Deviations and readings".
"""

from __future__ import annotations

from urllib.parse import urlparse, urlunparse

import pandas as pd

from qpp.report.context import Context, Section
from qpp.report.deviations import READINGS, run_values
from qpp.report.md import esc, esc_prose, table
from qpp.report.runs import metric
from qpp.report.variants import OTHER, REFUSED
from qpp.tracking import schema

__all__ = ["EXPECTED_METRICS", "anchor", "contents", "deviations", "header", "headline", "run_counts", "safe_uri",
           "title"]

EXPECTED_METRICS = (schema.CONVERGED, schema.OPTIMAL_LENGTH, schema.PATH_OPTIMAL, schema.TRAIN_SECONDS,
                    schema.ENV_STEPS, schema.Q_UPDATES, schema.N_EPISODES)
"""Summary metrics every FINISHED run of the current schema has; the others (episodes_to_convergence,
path_length, path_over_optimal) are absent by design when a run is censored or its greedy path misses the goal."""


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


def run_counts(runs: pd.DataFrame) -> pd.DataFrame:
    """Runs per experiment: used, excluded by status, superseded, other variants, and the used runs' presets."""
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


TITLE = "# Reproduction report: Chen & Wang, path planning with improved Q-learning"
METADATA = "Where these numbers come from"


def title() -> list[str]:
    """The report's first lines: its title and that it is generated."""
    return [TITLE, "", "Generated file; do not edit. Regenerate with the command under "
            f"[{METADATA}](#{anchor(METADATA)}).", ""]


def anchor(heading: str) -> str:
    """The link target GitHub gives a heading: its text as shown, lower case, without punctuation but ``-`` and
    ``_``, spaces as ``-`` (markdown escapes and entities are read as the characters they show)."""
    import html
    import re

    text = html.unescape(re.sub(r"\\(.)", r"\1", heading)).strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def contents(sections: list[Section]) -> list[str]:
    """The table of contents: a link to each section's heading (``## ...``), then to the metadata and readings."""
    headings = []
    for s in sections:
        first = next((line for line in s.markdown.splitlines() if line.startswith("## ")), None)
        if first is not None:
            headings.append(first[3:].strip())
    headings += [METADATA, "Deviations and readings"]
    seen: dict[str, int] = {}
    lines = ["## Contents", ""]
    for h in headings:
        a = anchor(h)
        n = seen.get(a, 0)
        seen[a] = n + 1
        lines.append(f"- [{h}](#{a}{'-' + str(n) if n else ''})")
    return lines + [""]


def header(ctx: Context, counts: pd.DataFrame, command: str, uri: str | None, commit: str, date: str,
            sections: list[Section]) -> list[str]:
    """The metadata's lines: command, commit, store, date, runs per experiment (`run_counts`), what is partial."""
    shown = counts if ctx.selected is None else counts[counts["experiment"].isin(ctx.selected)]
    rows = [[esc(r.experiment), esc(r.mlflow), str(r.used), str(r.FAILED), str(r.KILLED), str(r.RUNNING),
             str(r.superseded), str(r.variants), esc(r.presets) or "–"] for r in shown.itertuples()]
    lines = [
        f"## {METADATA}",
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


def headline(sections: list[Section]) -> list[str]:
    """One line per paper table (and Table 4's family) and per comparison with a headline of its own."""
    paper = [s for s in sections if s.key.startswith("table") and s.title.startswith("Table")
             and s.status != "not selected"]
    own = [s for s in sections if s.headline and s not in paper and s.status != "not selected"]
    lines = ["## Headline: the paper's four tables, paper versus ours" if paper else "## Headline", ""]
    for s in paper:
        lines.append(f"- {s.headline}" if s.headline else f"- {esc(s.title.split(':')[0])}: {s.status}.")
    lines += [f"- {s.headline}" for s in own]
    if not paper and not own:
        lines.append("- No comparison in this report has runs to compare.")
    return lines + [""]


def deviations(ctx: Context) -> list[str]:
    """The closing section: every reading of `qpp.report.deviations.READINGS`, and the deciding keys' values."""
    lines = ["## Deviations and readings", "",
             "Every reading of docs/readings.md (and choice of the code) that the numbers above depend on. \"Ours\" marks a choice the "
             "paper leaves open; the others read an ambiguous or misprinted passage.", ""]
    for r in READINGS:
        lines.append(f"- **{esc(r.topic)}**{' (ours)' if r.ours else ''}: {esc_prose(r.text)} ({esc(r.where)})")
    values = run_values(ctx.used)
    if values:
        lines += ["", "Values of the deciding config keys in the runs used:", ""]
        lines += [f"- {esc(label)}: {esc(text)}" for label, text in values]
    return lines + [""]
