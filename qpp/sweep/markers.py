"""The outcome every job of a sweep leaves in the sweep folder, for the progress line and the sweep summary."""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from qpp import tracking
from qpp.console import error_text
from qpp.run.artifacts import jsonable

log = logging.getLogger("qpp.train")

MARKERS = ".qpp_jobs"
"""Folder of the sweep dir where every job leaves ``<job num>.json`` (its outcome) for the sweep summary."""


def marker_dir(sweep_dir: str | Path) -> Path:
    return Path(sweep_dir) / MARKERS


def write_marker(sweep_dir: str | Path, num: Any, outcome: dict[str, Any]) -> None:
    """The job's outcome for the sweep summary; a sweep folder that cannot take it (full) is logged, and the
    summary counts the job as never reported."""
    folder = marker_dir(sweep_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{num}.json.tmp"
        tmp.write_text(tracking.scrub(json.dumps({k: jsonable(v) for k, v in outcome.items()}, default=str)))
        tmp.replace(folder / f"{num}.json")
    except OSError as e:
        log.error("job %s: could not record its outcome in %s: %s", num, folder, error_text(e))


def read_markers(sweep_dir: str | Path) -> list[dict[str, Any]]:
    """The outcomes the jobs of a sweep left (see MARKERS), in job order."""
    folder = marker_dir(sweep_dir)
    found = []
    for path in sorted(folder.glob("*.json"), key=lambda p: int(p.stem) if p.stem.isdigit() else -1):
        try:
            found.append(json.loads(path.read_text()))
        except (OSError, ValueError):
            continue
    return found


def count_outcomes(outcomes: Sequence[dict[str, Any]]) -> dict[str, int]:
    """Jobs per status: FINISHED, SKIPPED, FAILED (run raised), INVALID (config error), KILLED."""
    counts = {"FINISHED": 0, "SKIPPED": 0, "FAILED": 0, "INVALID": 0, "KILLED": 0}
    for o in outcomes:
        counts[str(o.get("status"))] = counts.get(str(o.get("status")), 0) + 1
    return counts
