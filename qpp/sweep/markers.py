"""The outcome every job of a sweep leaves in the sweep folder, for the progress line and the sweep summary."""

from __future__ import annotations

import json
import logging
import os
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
    return MarkerReader(sweep_dir).read()


class MarkerReader:
    """`read_markers` again and again (the progress line's poll): a marker is parsed once, and again only when
    its file changes (size or modification time), so a poll costs a folder listing, not every job's file."""

    def __init__(self, sweep_dir: str | Path) -> None:
        self.folder = marker_dir(sweep_dir)
        self._known: dict[str, tuple[tuple[int, int], dict[str, Any]]] = {}

    def read(self) -> list[dict[str, Any]]:
        try:
            entries = [e for e in os.scandir(self.folder) if e.name.endswith(".json") and not e.name.startswith(".")]
        except OSError:
            return []
        found = []
        for entry in entries:
            try:
                st = entry.stat()
                stamp = (st.st_mtime_ns, st.st_size)
                known = self._known.get(entry.name)
                if known is None or known[0] != stamp:
                    known = self._known[entry.name] = (stamp, json.loads(Path(entry.path).read_text()))
            except (OSError, ValueError):
                continue
            stem = entry.name[: -len(".json")]
            found.append((int(stem) if stem.isdigit() else -1, known[1]))
        found.sort(key=lambda pair: pair[0])
        return [outcome for _, outcome in found]


def count_outcomes(outcomes: Sequence[dict[str, Any]]) -> dict[str, int]:
    """Jobs per status: FINISHED, SKIPPED, FAILED (run raised), INVALID (config error), KILLED."""
    counts = {"FINISHED": 0, "SKIPPED": 0, "FAILED": 0, "INVALID": 0, "KILLED": 0}
    for o in outcomes:
        counts[str(o.get("status"))] = counts.get(str(o.get("status")), 0) + 1
    return counts
