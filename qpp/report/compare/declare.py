"""Comparisons as declared data: `Comparison` (one declaration of conf/report/comparisons/, or an experiment's
default), read from the composed ``report`` node (`declared`) or, outside a Hydra app, from the conf/ folder's
files with the same schema (`read_declarations`), and the report's plan (`plan`): every declared comparison in
order, then a default comparison for each experiment of the store that no declaration names.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

__all__ = ["Comparison", "declared", "default_comparison", "plan", "read_declarations"]


@dataclass(frozen=True)
class Comparison:
    """One comparison: the data of a `qpp.config.report.ComparisonConfig`, plus its key."""

    key: str
    """The declaration's name (conf/report/comparisons/<key>.yaml), or the experiment of a default comparison."""
    title: str
    experiments: tuple[str, ...]
    preset: tuple[str, ...] | None = None
    variant: tuple[str, ...] | None = None
    map: tuple[str, ...] | None = None
    map_family: tuple[str, ...] | None = None
    baseline: str | None = None
    metric: str = "episodes"
    criterion: str | None = None
    group: tuple[str, ...] = ("map", "map_family", "across")
    columns: tuple[str, ...] = ()
    figures: tuple[str, ...] = ()
    controls: tuple[Mapping[str, Any], ...] = ()
    renderer: str | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    declared: bool = True
    """False for an experiment's default comparison (no declaration names it)."""

    def option(self, name: str, default: Any = None) -> Any:
        """The renderer's setting `name` (``options.<name>``)."""
        return self.options.get(name, default)


def _tuple(value: Any) -> tuple[str, ...] | None:
    if value is None:
        return None
    if isinstance(value, str):
        return (value,)
    return tuple(str(v) for v in value)


def _from_node(key: str, node: Mapping[str, Any]) -> Comparison:
    from qpp.config.report import COLUMNS, FIGURE_KINDS

    runs = node.get("runs") or {}
    experiments = _tuple(node.get("experiments")) or (key,)
    return Comparison(
        key=key, title=str(node.get("title") or f"Experiment {key}"), experiments=experiments,
        preset=_tuple(runs.get("preset")), variant=_tuple(runs.get("variant")), map=_tuple(runs.get("map")),
        map_family=_tuple(runs.get("map_family")), baseline=node.get("baseline"),
        metric=str(node.get("metric") or "episodes"), criterion=node.get("criterion"),
        group=_tuple(node.get("group")) or (), columns=_tuple(node.get("columns")) or tuple(COLUMNS),
        figures=_tuple(node.get("figures")) if node.get("figures") is not None else tuple(FIGURE_KINDS),
        controls=tuple(dict(c) for c in node.get("controls") or ()), renderer=node.get("renderer"),
        options=dict(node.get("options") or {}))


def declared(report: Any) -> list[Comparison]:
    """The comparisons of a composed ``report`` node (``cfg.report``: its ``comparisons``), in their order."""
    from omegaconf import DictConfig, OmegaConf

    node = report.get("comparisons") if report is not None else None
    if node is None:
        return []
    data = OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else dict(node)
    return [_from_node(str(k), v) for k, v in data.items()]


def read_declarations(conf_dir: str | Path, names: Sequence[str] | None = None) -> list[Comparison]:
    """The comparisons that conf/report.yaml lists (or `names`), read from conf/report/comparisons/ and checked
    against the schema as Hydra composes them: the same data without a Hydra app (tests, notebooks)."""
    from omegaconf import OmegaConf

    from qpp.config.report import ComparisonConfig

    folder = Path(conf_dir) / "report" / "comparisons"
    if names is None:
        names = _listed(Path(conf_dir) / "report.yaml")
    out = []
    for name in names:
        loaded = OmegaConf.to_container(OmegaConf.load(folder / f"{name}.yaml"), resolve=False)
        for key, body in (loaded or {}).items():
            node = OmegaConf.merge(OmegaConf.structured(ComparisonConfig), body)
            out.append(_from_node(str(key), OmegaConf.to_container(node, resolve=True)))
    return out


def _listed(primary: Path) -> list[str]:
    """The comparisons that the defaults list of `primary` (conf/report.yaml) selects."""
    from omegaconf import OmegaConf

    for entry in OmegaConf.to_container(OmegaConf.load(primary)).get("defaults", []):
        if isinstance(entry, dict) and "report/comparisons" in entry:
            chosen = entry["report/comparisons"]
            return [chosen] if isinstance(chosen, str) else list(chosen or [])
    return []


def default_comparison(experiment: str) -> Comparison:
    """The comparison of an experiment that no declaration names: every variant, per map (and map family),
    across maps when there are several, against report.baseline; every column and figure of the engine."""
    from qpp.config.report import COLUMNS, FIGURE_KINDS

    return Comparison(key=experiment, title=f"Experiment {experiment}", experiments=(experiment,),
                      columns=tuple(COLUMNS), figures=tuple(FIGURE_KINDS), declared=False)


def plan(comparisons: Iterable[Comparison], experiments: Iterable[str]) -> list[Comparison]:
    """`comparisons`, then a default comparison for every one of `experiments` (sorted) that none of them names."""
    out = list(comparisons)
    named = {e for c in out for e in c.experiments}
    keys = {c.key for c in out}
    for name in sorted(set(experiments) - named):
        default = default_comparison(name)
        if default.key in keys:  # a declaration of that name reads other experiments: keep both apart
            default = replace(default, key=f"{name}_runs")
        out.append(default)
    return out
