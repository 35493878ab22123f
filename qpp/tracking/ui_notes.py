"""What ``make mlflow-ui`` knows of an experiment's runs (`Facts`, one search) and the description it writes.

The description (``mlflow.note.content``, the experiment page's About text) says what the experiment is (a paper
table's caption and the paper's means, from the neutral `qpp.paper`), then its presets, maps, seeds and runs.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from qpp.tracking import schema

EXPERIMENT_NOTES = {
    "ablation_ladder": "Ablation ladder: q with the paper's switches added one at a time (L, B, C, S, T, P, "
                       "PT, E, R, D) on env1; each rung against its parent.",
    "ablation_loo": "Leave-one-out ablation: dyna_sspfq with each switch removed in turn, on env1.",
    "baselines": "Classical baselines the paper never compared with (Dyna-Q, prioritized sweeping, "
                 "Watkins Q(lambda)) beside q and dyna_sspfq, same loop and convergence criterion.",
    "movingai": "Moving AI benchmark maps, sampled scenarios, 8 moves: 6 presets.",
    "scaling": "Scaling study: 5 presets on random maps 16..128 (log-log slopes; censored runs hit a cap).",
}
"""Headlines of the experiments that are not paper tables (a paper table's comes from qpp.paper)."""


def headline(name: str) -> str | None:
    """What the experiment is: a paper table's caption and the paper's means, or `EXPERIMENT_NOTES`."""
    from qpp.paper import PAPER_RUNS, PAPER_TABLES

    spec = PAPER_TABLES.get(name)
    if spec is None:
        return EXPERIMENT_NOTES.get(name)
    base, better = spec.paper(spec.baseline), spec.paper(spec.improved)
    where = f"on {spec.map} after training on env1" if spec.transfer else f"on {spec.map}"
    return (f"Table {spec.number}: {spec.baseline} vs {spec.improved} {where}, {PAPER_RUNS} seeds; paper means "
            f"{base.mean:.2f} ({spec.baseline}) vs {better.mean:.2f} ({spec.improved}) episodes to convergence.")


@dataclass
class Facts:
    """What the runs of one experiment hold (from one search)."""

    runs: int
    finished: int
    presets: list[str]
    maps: list[str]
    seeds: list[int]
    tags: set[str]
    params: set[str]
    metrics: set[str]
    groups: Counter = field(default_factory=Counter)
    """(preset, variant label, map) -> runs."""
    unlabelled: dict[str, str] = field(default_factory=dict)
    """Run id -> the label of a run that has no ``qpp.variant_label`` tag (logged before labels existed)."""


def run_label(run: Any, conf_dir: Any = None) -> str:
    """A run's variant label: its tag, else computed from its params (`qpp.variant.readable_label`)."""
    from qpp.variant import readable_label

    tag = run.data.tags.get(schema.VARIANT_LABEL)
    if tag:
        return tag
    return readable_label(run.data.params, conf_dir=conf_dir, preset=run.data.tags.get(schema.PRESET) or "unknown")


def search_all(client: Any, experiment_id: str) -> list:
    """Every active run of the experiment, all statuses (pages of 5000)."""
    from mlflow.entities import ViewType

    runs, token = [], None
    while True:
        page = client.search_runs([experiment_id], run_view_type=ViewType.ACTIVE_ONLY, max_results=5000,
                                  page_token=token)
        runs.extend(page)
        token = page.token
        if not token:
            return runs


def collect(client: Any, experiment_id: str, conf_dir: Any = None) -> Facts:
    """Facts of every run of the experiment (active runs, all statuses)."""
    runs = search_all(client, experiment_id)
    tags, params, metrics = set(), set(), set()
    presets, maps, seeds = set(), set(), set()
    groups: Counter = Counter()
    unlabelled = {}
    for r in runs:
        tags.update(r.data.tags)
        params.update(r.data.params)
        metrics.update(r.data.metrics)
        preset, where = r.data.tags.get(schema.PRESET), r.data.tags.get(schema.MAP)
        presets.add(preset)
        maps.add(where)
        seed = r.data.params.get("seed")
        if seed is not None and seed.isdigit():
            seeds.add(int(seed))
        label = run_label(r, conf_dir)
        if schema.VARIANT_LABEL not in r.data.tags:
            unlabelled[r.info.run_id] = label
        groups[(preset or "", label, where or "")] += 1
    if unlabelled:
        tags.add(schema.VARIANT_LABEL)
    return Facts(runs=len(runs), finished=sum(r.info.status == "FINISHED" for r in runs),
                 presets=sorted(p for p in presets if p), maps=sorted(m for m in maps if m), seeds=sorted(seeds),
                 tags=tags, params=params, metrics=metrics, groups=groups, unlabelled=unlabelled)


def _seed_text(seeds: Sequence[int]) -> str:
    if not seeds:
        return "no seeds"
    if list(seeds) == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"seeds {seeds[0]}..{seeds[-1]}"
    return "seeds " + ", ".join(map(str, seeds)) if len(seeds) <= 10 else f"{len(seeds)} seeds"


def _listing(items: Sequence[str], limit: int = 12) -> str:
    return ", ".join(items) if len(items) <= limit else ", ".join(items[:limit]) + f" and {len(items) - limit} more"


def description(name: str, facts: Facts, grouping: str) -> str:
    """The experiment's description (Markdown, the UI renders it): headline, then what its runs hold; `grouping`
    says how the runs table is grouped."""
    labels = sorted({label for _, label, _ in facts.groups})
    lines = [headline(name) or f"qpp experiment `{name}`.", ""]
    lines.append(f"{facts.runs} runs ({facts.finished} FINISHED): presets {_listing(facts.presets) or 'none'}; "
                 f"maps {_listing(facts.maps) or 'none'}; {_seed_text(facts.seeds)}; variants "
                 f"{_listing(labels) or 'none'}.")
    lines.append("")
    lines.append(f"The runs table opened by `make mlflow-ui` is grouped by {grouping}; every run's own description "
                 "says its preset, switches, map, seed and outcome. Edit this text freely: `make mlflow-ui` "
                 "keeps an edited description.")
    return "\n".join(lines)
