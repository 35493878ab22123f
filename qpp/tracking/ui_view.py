"""The runs table ``make mlflow-ui`` opens: the saved views (columns, groups, charts, filter) and the links to them.

* A saved view is an experiment tag ``mlflow.sharedViewState.<key>`` in the format the UI's *Save view* writes
  (a name, times, and the view state), listed in the runs page's *Views* menu and opened by the URL parameter
  ``viewStateShareKey=<key>``: the columns (`COLUMNS`), the groups (by variant label, ``qpp.variant_label``, and by
  map when the experiment has several maps: a group is one variant on one map), charts over every group
  (``runsHiddenMode=SHOW_ALL``), and a runs filter. (The UI ignores a saved view when the URL has a filter of
  its own, so a filter is part of the view.)
* The UI loads `PAGE` runs at once (more with *Load more*) and averages a group over the runs it has loaded. An
  experiment of at most `PAGE` runs has one view, ``qpp`` (`VIEW_NAME`). A larger one has one view per preset
  (filter ``tags.`qpp.preset` = '...'``), or per variant, or per variant and map, the coarsest that holds at most
  `PAGE` runs (`links`), keys ``qpp-1``, ``qpp-2``, ...: each covers whole groups.
* The seed is a tag column (``qpp.seed``), not the param: the UI averages numeric params over a group.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any
from urllib.parse import quote

from qpp.tracking import schema
from qpp.tracking.ui_notes import Facts

VIEW_KEY = "qpp"
"""The saved view's share key: experiment tag ``mlflow.sharedViewState.<VIEW_KEY>``, URL ``viewStateShareKey``."""
VIEW_PREFIX = "mlflow.sharedViewState."
"""The experiment tags of MLflow's saved views: ``<VIEW_PREFIX><share key>``."""
VIEW_TAG = VIEW_PREFIX + VIEW_KEY
VIEW_NAME = "qpp: runs by variant"
"""The saved view's name in the UI's *Views* list."""

PAGE = 100
"""Runs the MLflow UI loads at once (its runs table's page; *Load more* adds the next)."""

COLUMNS = (
    ("tags", schema.VARIANT_LABEL), ("tags", schema.MAP), ("tags", schema.SEED), ("tags", schema.INFORMATION),
    ("metrics", schema.EPISODES_TO_CONVERGENCE), ("metrics", schema.CONVERGED), ("metrics", schema.PATH_OVER_OPTIMAL),
    ("metrics", schema.N_EPISODES), ("metrics", schema.ENV_STEPS), ("metrics", schema.TRAIN_SECONDS),
)
"""The runs table's columns, in order (MLflow's column keys are ``<group>.`<name>```); a tag, param or metric
that no run of the experiment has is left out."""


RUN_NAME_COLUMN = "attributes.`Run Name`"
"""The UI's own run-name column (it shows a group's name too: wide enough for a label)."""
WIDTHS = {"label": 240, schema.EPISODES_TO_CONVERGENCE: 180, schema.PATH_OVER_OPTIMAL: 150, schema.TRAIN_SECONDS: 120}
"""Column widths in pixels (by name) wider than the UI's 100, so that labels and metric names read whole."""


def column_key(group: str, name: str) -> str:
    """MLflow's runs-table column key: ``tags.`qpp.preset```, ``metrics.`converged```."""
    return f"{group}.`{name}`"


def group_tags(facts: Facts) -> list[str]:
    """The tags the runs table is grouped by: the variant label, then the map when there are several."""
    return [schema.VARIANT_LABEL] + ([schema.MAP] if len(facts.maps) > 1 else [])


def grouping_text(facts: Facts) -> str:
    return " and ".join(f"`{t}`" for t in group_tags(facts))


def view_state(facts: Facts, search: str | None = None) -> dict[str, Any]:
    """The saved view (MLflow's shared view state): columns, groups, charts over every group, and the runs filter
    `search` (None: every run)."""
    present = {"tags": facts.tags, "params": facts.params, "metrics": facts.metrics}
    columns = [column_key(g, n) for g, n in COLUMNS if n in present[g]]
    groups = [{"mode": "tag", "groupByData": t} for t in group_tags(facts)]
    widths = {RUN_NAME_COLUMN: 300, column_key("tags", schema.VARIANT_LABEL): WIDTHS["label"]}
    widths.update({column_key("metrics", n): w for n, w in WIDTHS.items() if column_key("metrics", n) in columns})
    return {
        "selectedColumns": columns,
        "columnOrder": [RUN_NAME_COLUMN, *columns, "runDateAndNestInfo", "duration"],
        "columnWidths": {k: w for k, w in widths.items() if k == RUN_NAME_COLUMN or k in columns},
        "runsHiddenMode": "SHOW_ALL",
        "groupBy": {"aggregateFunction": "average", "groupByKeys": groups},
        "groupsExpanded": {},
        "useGroupedValuesInCharts": True,
        "hideEmptyCharts": True,
        "viewMaximized": False,
        "runListHidden": False,
        "isAccordionReordered": False,
        "globalLineChartConfig": {"xAxisKey": "step", "lineSmoothness": 0, "selectedXAxisMetricKey": ""},
        **({"searchFilter": search} if search else {}),
    }


def saved_view(state: dict[str, Any], current: str | None, name: str = VIEW_NAME) -> str | None:
    """The saved-view tag value for `state` (MLflow's envelope: `name`, createdAt, updatedAt in ms, and the view
    state as a JSON string), or None when `current` already holds that state under that name."""
    import time

    text = json.dumps(state, sort_keys=True)
    created = None
    if current:
        try:
            old = json.loads(current)
            if old.get("state") == text and old.get("name") == name:
                return None
            created = int(old["createdAt"])
        except (ValueError, TypeError, KeyError, AttributeError):
            pass
    now = int(time.time() * 1000)
    return json.dumps({"name": name, "createdAt": created or now, "updatedAt": now, "state": text})


def runs_url(base: str, experiment_id: str, key: str = VIEW_KEY) -> str:
    """The URL that opens the experiment's runs table, model-training view, with the saved view `key`. `base` is
    the UI's address, or its opener page (`qpp.tracking.ui_app`)."""
    return (f"{base.rstrip('/')}/#/experiments/{quote(str(experiment_id))}/runs"
            f"?viewStateShareKey={quote(key)}&workflowType=machine_learning")


def _is(tag: str, value: str) -> str:
    quote_mark = '"' if "'" in value else "'"
    return f"tags.`{tag}` = {quote_mark}{value}{quote_mark}"


@dataclass
class Link:
    """One link (and saved view) of an experiment: what it covers, its run count, its runs filter (None: every
    run), its view's share key."""

    what: str
    runs: int
    search: str | None
    key: str = VIEW_KEY

    @property
    def tag(self) -> str:
        """The experiment tag that holds the view."""
        return VIEW_PREFIX + self.key

    @property
    def name(self) -> str:
        """The view's name in the UI's *Views* menu."""
        return VIEW_NAME if self.search is None else f"qpp: {self.what}"

    @property
    def partial(self) -> bool:
        """True when the link holds more runs than the UI loads at once (one group that big)."""
        return self.runs > PAGE


def links(facts: Facts) -> list[Link]:
    """The links of an experiment: one when it has at most `PAGE` runs; else, for each preset, the coarsest
    filter (preset, variant label, label and map) whose links each hold at most `PAGE` runs."""
    if facts.runs <= PAGE:
        return [Link("every run", facts.runs, None)]
    out = []
    for preset in sorted({p for p, _, _ in facts.groups}):
        mine = {(label, where): n for (p, label, where), n in facts.groups.items() if p == preset}
        total = sum(mine.values())
        if total <= PAGE:
            out.append(Link(preset, total, _is(schema.PRESET, preset)))
            continue
        for label in sorted({label for label, _ in mine}):
            count = sum(n for (lab, _), n in mine.items() if lab == label)
            if count <= PAGE:
                out.append(Link(label, count, _is(schema.VARIANT_LABEL, label)))
                continue
            for (lab, where), n in sorted(mine.items()):
                if lab == label:
                    out.append(Link(f"{label} on {where}", n,
                                    f"{_is(schema.VARIANT_LABEL, label)} AND {_is(schema.MAP, where)}"))
    for i, link in enumerate(out, 1):
        link.key = f"{VIEW_KEY}-{i}"
    return out


def is_qpp_view(tag: str) -> bool:
    """Whether an experiment tag is one of the saved views this module writes (``qpp`` or ``qpp-<n>``)."""
    key = tag.removeprefix(VIEW_TAG)
    return tag.startswith(VIEW_TAG) and (key == "" or (key.startswith("-") and key[1:].isdigit()))


def link_lines(name: str, runs: int, urls: Iterable[tuple[Link, str]], width: int) -> list[str]:
    """The listing's lines of one experiment: one line, or a line saying why it is split and one per link."""
    urls = list(urls)
    if len(urls) == 1 and urls[0][0].search is None:
        return [f"  {name:<{width}}  {runs:>5} runs  {urls[0][1]}"]
    lines = [f"  {name:<{width}}  {runs:>5} runs, more than the {PAGE} the UI loads at once: one link per group "
             f"of runs, so that no average is over part of a group"]
    inner = max(len(link.what) for link, _ in urls)
    for link, url in urls:
        note = f"  (one group of {link.runs} runs: click Load more until all are loaded)" if link.partial else ""
        lines.append(f"      {link.what:<{inner}}  {link.runs:>5} runs  {url}{note}")
    return lines
