"""Which jobs of a sweep draw the run's pictures by default (``tracking.figures=first``): the lowest seed of each
variant and map.

The sweeper knows every job's overrides before the first starts; `record` writes the numbers of the jobs that
have the lowest ``seed`` among the jobs whose other overrides are the same (one variant on one map) into the
sweep folder (`FILE`), and each job, wherever it runs (in process, a joblib worker, a cluster node: the sweep
folder is shared), reads it (`is_first`). A rerun of the sweep records the same jobs again.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from pathlib import Path

FILE = ".qpp_first_seeds.json"
"""The sweep folder's record of the jobs that draw pictures: ``{"jobs": [numbers]}``."""


def first_seed_jobs(jobs: Iterable[Sequence[str]]) -> list[int]:
    """The numbers (0-based, in order) of the jobs whose ``seed=`` is the lowest among the jobs with the same
    other overrides; a group without seeds (or with a seed that is not a number) has its first job."""
    best: dict[tuple[str, ...], tuple[int, int]] = {}
    for num, overrides in enumerate(jobs):
        seed, rest = None, []
        for override in overrides:
            key, _, value = override.partition("=")
            if key.lstrip("+~") == "seed":
                seed = int(value) if value.lstrip("-").isdigit() else None
            else:
                rest.append(override)
        group = tuple(sorted(rest))
        rank = (seed if seed is not None else 0, num)
        if group not in best or rank < best[group]:
            best[group] = rank
    return sorted(num for _, num in best.values())


def record(sweep_dir: str | Path, jobs: Iterable[Sequence[str]]) -> Path:
    """Write `first_seed_jobs` of the sweep into its folder; the file."""
    path = Path(sweep_dir) / FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps({"jobs": first_seed_jobs(jobs)}))
    tmp.replace(path)
    return path


def is_first(sweep_dir: str | Path, num: int) -> bool:
    """Whether job `num` of the sweep in `sweep_dir` draws pictures (False when the sweep recorded none: another
    sweeper than qpp's)."""
    try:
        return int(num) in set(json.loads((Path(sweep_dir) / FILE).read_text()).get("jobs", ()))
    except (OSError, ValueError, TypeError, AttributeError):
        return False
