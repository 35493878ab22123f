"""Which variant of each experiment, preset and map the report uses, and which it shows apart or refuses.

A run's variant is read from its params and its maps' contents (`qpp.variant.variant_id`, `map_digests`; runs
without config params, such as older or synthetic ones, have the empty variant). A run logged before the map
digest tags has an unknown digest: it takes the one digest of the runs of its experiment, preset, map and config
when they agree on one, and otherwise stays unknown (its params alone make its variant); the optimal length of
every run is compared all the same (`mixed_maps`). For each experiment whose sections compare presets as one variant each
(`SINGLE`: the paper's tables, the ablations, the baselines; and every experiment a one-variant renderer draws,
`qpp.report.sections.ONE_VARIANT`, such as the scaling studies) and each preset and map in it (a *cell*), `select`
keeps the runs of one variant:

1. the variant of the runs tagged with empty ``qpp.overrides`` (run by the experiment's own sweep, nothing
   added), when that is one variant and no untagged run has another;
2. else the only variant of the cell, unless each of its runs says it was made with undeclared overrides;
3. else the experiment's declared variants, composed from the app's conf/ folder that the entry point gives
   (`select`'s `conf_dir`; `qpp.variant.declared_variants`, only in this rare case: ~0.4 s a compose; a cell
   whose runs hold several declared variants keeps them all, and a table that needs one refuses them).

Runs of the other variants are marked ``other variant`` (shown apart by the sections). A cell with several
variants none of which can be told to be the declared one is *refused*: none of its runs is used and
`Selection.refusals` holds one line naming the keys that differ and their run counts.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from qpp import variant
from qpp.tracking import schema

__all__ = ["OTHER", "REFUSED", "SINGLE", "Selection", "differing_keys", "map_digests", "mixed_keys", "mixed_maps",
           "mixed_reason", "run_params", "select", "variant_columns", "variant_ids"]

OTHER = "other variant"
"""`excluded` of a FINISHED run of another variant than the one its cell uses."""

REFUSED = "refused (mixed configs)"
"""`excluded` of a FINISHED run of a refused cell."""

_NO_PARAMS = ""

SINGLE = (*variant.PAPER_EXPERIMENTS, "baselines")
"""Experiments whose sections use one variant per preset and map (the others, e.g. the readings, compare
variants of a preset by design)."""


def run_params(row: Mapping) -> dict[str, str]:
    """The flattened config params of a runs-frame row (``params.<key>`` columns that are set)."""
    return {k[7:]: str(v) for k, v in row.items() if k.startswith("params.") and v is not None and not pd.isna(v)}


DIGEST = "map.digest"
"""The maps' contents (shortened) beside a run's params where the report names what differs among runs."""


def _tag(frame: pd.DataFrame, name: str) -> pd.Series:
    col = f"tags.{name}"
    values = frame[col] if col in frame.columns else pd.Series(None, index=frame.index, dtype=object)
    return values.where(values.notna() & (values.astype(str) != ""), None)


def map_digests(frame: pd.DataFrame, config_ids: pd.Series) -> pd.Series:
    """Each run's maps' contents (`qpp.variant.maps_digest` of its digest tags), None where unknown; a run without
    the tags takes the one digest of the runs of its experiment, preset, map and `config_ids` (its params' variant)
    when they agree on one."""
    raw = pd.Series([variant.maps_digest(m, s) for m, s in zip(_tag(frame, schema.MAP_DIGEST),
                                                                _tag(frame, schema.SOURCE_MAP_DIGEST))],
                    index=frame.index, dtype=object)
    if raw.isna().all() or raw.notna().all():
        return raw
    parts = [frame[c].astype(str) for c in ("experiment", "preset", "map") if c in frame.columns]
    group = pd.concat([*parts, config_ids.astype(str)], axis=1).agg("\x1f".join, axis=1)
    known = raw.dropna()
    agreed = known.groupby(group[known.index]).agg(lambda x: x.iloc[0] if x.nunique() == 1 else None)
    return raw.where(raw.notna(), group.map(agreed.to_dict()))


def variant_columns(frame: pd.DataFrame) -> tuple[pd.Series, pd.Series]:
    """(maps' contents, variant id) of each run (`map_digests`, `qpp.variant.variant_id`); for a run without config
    params its tag ``qpp.variant``, else ''."""
    col = f"tags.{schema.VARIANT}"
    tag = frame[col] if col in frame.columns else pd.Series(None, index=frame.index)
    fallback = tag.where(tag.notna(), _NO_PARAMS).astype(str)
    cols = [c for c in frame.columns if c.startswith("params.")]
    if "params.algorithm.name" not in cols:
        return map_digests(frame, fallback), fallback.astype(object)
    params = [run_params(row) if pd.notna(row.get("params.algorithm.name")) else None
              for _, row in frame[cols].iterrows()]
    config = pd.Series([variant.variant_id(p) if p is not None else o for p, o in zip(params, fallback)],
                       index=frame.index, dtype=object)
    digests = map_digests(frame, config)
    ids = [variant.variant_id(p, d) if p is not None else o for p, d, o in zip(params, digests, fallback)]
    return digests, pd.Series(ids, index=frame.index, dtype=object)


def variant_ids(frame: pd.DataFrame) -> pd.Series:
    """Each run's variant id (`variant_columns`)."""
    return variant_columns(frame)[1]


def _cell(params: Mapping[str, str]) -> str:
    """The map part of a variant (map keys and a transfer source, not their contents) that tells the cells of a
    preset apart."""
    own = variant.variant_params(params)
    return repr(sorted((k, v) for k, v in own.items() if k.startswith(("map.", "experiment.transfer.")) and k != DIGEST))


def _with_digest(params: dict[str, str], digest: object) -> dict[str, str]:
    return {**params, DIGEST: str(digest)[:12]} if isinstance(digest, str) and digest else params


def mixed_maps(runs: pd.DataFrame, experiment: str, by: Sequence[str] = ("map",)) -> str | None:
    """Why `runs`, pooled per `by`, cannot be one table (None when they can): runs of one map name made on
    different contents of it (their known map digests differ) or scored against different optimal lengths."""
    from qpp.report.runs import metric

    for key, part in runs.groupby(list(by), sort=True) if len(runs) else ():
        where = "/".join(str(k) for k in (key if isinstance(key, tuple) else (key,)))
        digests = part["map_digest"].dropna().map(lambda d: str(d)[:12]) if "map_digest" in part else pd.Series([])
        if digests.nunique() > 1:
            return (f"the runs of {experiment} on {where} were made on {digests.nunique()} different contents of the "
                    f"map (map digest {_counts(digests)}); rerun them on one map (rerun=true), or keep the others "
                    "in another experiment (tracking.experiment=...)")
        optimum = metric(part, schema.OPTIMAL_LENGTH).dropna().round(9)
        if optimum.nunique() > 1:
            return (f"the runs of {experiment} on {where} disagree on the optimal length ({_counts(optimum)}): the map "
                    "changed between them; rerun them on one map (rerun=true), or keep the others in another "
                    "experiment (tracking.experiment=...)")
    return None


def _counts(values: pd.Series) -> str:
    return ", ".join(f"{v}: {n} run{'s' if n != 1 else ''}" for v, n in values.value_counts().sort_index().items())


def mixed_keys(params: Iterable[Mapping[str, str]], runs: Iterable[int] | None = None,
               only: tuple[str, ...] | None = None) -> list[str]:
    """"key (value: n runs, ...)" for every variant key whose value differs among the `params` of some runs
    (`runs`: how many runs each stands for, default 1 each); `only` limits the keys to those prefixes."""
    params = list(params)
    weights = list(runs) if runs is not None else [1] * len(params)
    defaults = variant.schema_defaults()
    own = [variant.variant_params(p) for p in params]
    keys = sorted({k for p in own for k in p})
    out = []
    for key in keys:
        if only is not None and not key.startswith(only):
            continue
        values = pd.Series([o.get(key, defaults.get(key, "null")) for o, w in zip(own, weights) for _ in range(w)])
        if values.nunique() > 1:
            out.append(f"{key} ({_counts(values)})")
    return out


def differing_keys(runs: pd.DataFrame, most: int = 6) -> list[str]:
    """"key (value: n runs, ...)" for every config param whose value differs among `runs` (a key some runs lack
    counts as 'missing'); a key with more than `most` values is shown as "key (k values)"."""
    out = []
    for col in sorted(c for c in runs.columns if c.startswith("params.")):
        values = runs[col].where(runs[col].notna(), "missing").astype(str)
        if values.nunique() <= 1:
            continue
        key = col[7:]
        out.append(f"{key} ({values.nunique()} values)" if values.nunique() > most else f"{key} ({_counts(values)})")
    return out


def mixed_reason(runs: pd.DataFrame, presets: Sequence[str], experiment: str) -> str | None:
    """Why a table's runs cannot be compared (None when they can): runs of one map on different contents or
    optimal lengths (`mixed_maps`), a preset with runs of two variants, or presets that differ in a shared key
    (train, convergence, map, transfer source)."""
    maps = mixed_maps(runs, experiment)
    if maps is not None:
        return maps
    firsts, counts, by = [], [], []
    for p in presets:
        part = runs[runs["preset"] == p]
        if part["variant"].nunique() > 1:  # the selection keeps one variant per map: two maps of one name
            keys = mixed_keys([run_params(r) for r in part.filter(like="params.").to_dict("records")])
            return f"the runs of {p} in {experiment} differ in {'; '.join(keys) or 'their map'}"
        if len(part):
            firsts.append(run_params(part.filter(like="params.").iloc[0].to_dict()))
            counts.append(len(part))
            by.append(p)
    keys = mixed_keys(firsts, counts, only=("train.", "convergence.", "map.", "experiment.transfer."))
    if keys:
        return (f"its presets ({', '.join(by)}) were run with different settings: {'; '.join(keys)}; run them "
                f"with the same settings (python -m pipelines.train -m experiment={experiment})")
    return None


@dataclass
class Selection:
    """What `select` decided."""

    refusals: dict[tuple[str, str], str] = field(default_factory=dict)
    """(experiment, preset) -> the one line saying why its runs are not used (they mix configs)."""
    declared_checked: list[str] = field(default_factory=list)
    """Experiments whose declared variants were composed from conf/ (rule 3)."""


def select(runs: pd.DataFrame, conf_dir: str | Path | None, single: Iterable[str] = SINGLE) -> Selection:
    """Mark, in place, the FINISHED runs (``excluded == ''``) of `runs` (a normalised frame with a ``variant``
    column) that their cell does not use (`OTHER`, `REFUSED`), and add ``variant_label`` (the preset and the keys
    in which a run's variant differs from the one its cell uses, e.g. ``q (alpha=0.25)``). See the module doc.
    `conf_dir` is the app's conf/ folder that rule 3 composes the declared variants from; None: rule 3 finds none.
    `single`: the experiments whose cells keep one variant (`SINGLE`, and those a one-variant renderer draws)."""
    sel = Selection()
    runs["variant_label"] = runs["preset"].astype(str)
    live = runs[(runs["excluded"] == "") & runs["experiment"].isin(list(single))]
    if live.empty:
        return sel
    col = f"tags.{schema.OVERRIDES}"
    typed = live[col] if col in live.columns else pd.Series(None, index=live.index)
    digests = live["map_digest"] if "map_digest" in live.columns else pd.Series(None, index=live.index)
    params = {i: _with_digest(run_params(row), digests[i])
              for i, row in live.filter(like="params.").to_dict("index").items()}
    cells = pd.Series({i: _cell(params[i]) for i in live.index}, dtype=object)
    for (experiment, preset, _), part in live.groupby([live["experiment"], live["preset"], cells], sort=False):
        vids = list(dict.fromkeys(part["variant"]))
        tags = typed.loc[part.index]
        declared_tagged = set(part.loc[tags.fillna("\0") == "", "variant"])
        untagged = set(part.loc[tags.isna(), "variant"])
        chosen: str | list[str] | None
        if len(declared_tagged) == 1 and untagged <= declared_tagged:
            chosen = next(iter(declared_tagged))
        elif len(vids) == 1 and (untagged or declared_tagged):
            chosen = vids[0]
        else:
            declared = variant.declared_variants(str(experiment), str(conf_dir)) if conf_dir is not None else None
            if str(experiment) not in sel.declared_checked:
                sel.declared_checked.append(str(experiment))
            if declared is not None:
                matches = [v for v in vids if v in declared]
                chosen = matches or None
                reference = next((p for p in declared.values() if p.get("algorithm.name") == preset), None)
            else:
                chosen, reference = None, None
            if chosen is None and (untagged or declared_tagged):
                counts = part["variant"].value_counts()
                firsts = [params[part.index[part["variant"] == v][0]] for v in counts.index]
                keys = mixed_keys(firsts, counts.tolist()) or ["(no config key: an older schema?)"]
                why = ("none is its declared config" if declared is not None
                       else f"conf/experiment/{experiment}.yaml declares none of them" if conf_dir is not None
                       else "no conf/ was given to tell its declared config")
                sel.refusals[(str(experiment), str(preset))] = (
                    f"the runs of {preset} in {experiment} differ in {'; '.join(keys)}, and {why}: run the "
                    f"experiment's sweep, or keep other variants in another experiment (tracking.experiment=...)")
                runs.loc[part.index, "excluded"] = REFUSED
                _label(runs, part, params, reference, str(preset))
                continue
            if chosen is None:
                _label(runs, part, params, reference, str(preset))
                runs.loc[part.index, "excluded"] = OTHER
                continue
        used = part.index[part["variant"].isin(chosen if isinstance(chosen, list) else [chosen])]
        _label(runs, part, params, params[used[0]], str(preset))
        runs.loc[part.index.difference(used), "excluded"] = OTHER
    runs["used"] = runs["excluded"] == ""
    return sel


def _label(runs: pd.DataFrame, part: pd.DataFrame, params: dict, reference: Mapping[str, str] | None,
           preset: str) -> None:
    """``variant_label`` of the runs of `part`: the preset and the keys in which they differ from `reference`."""
    if reference is None:
        return
    for vid in set(part["variant"]):
        idx = part.index[part["variant"] == vid]
        runs.loc[idx, "variant_label"] = variant.label(preset, variant.differing(params[idx[0]], reference))
