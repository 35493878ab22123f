"""Preparing a run: everything known about it before training starts (`RunPlan`), and its description.

`prepare` checks the config once (`qpp.run.checks`), resolves the tracking URI once, and computes the run key,
params and tags; `open_experiment` then makes sure of the MLflow experiment, once per run. Names of tags are
those of `qpp.tracking.schema`.
"""

from __future__ import annotations

import getpass
import math
from dataclasses import dataclass
from typing import Any

from omegaconf import DictConfig
from omegaconf.errors import OmegaConfBaseException

from qpp import tracking, variant
from qpp.config import ConfigError
from qpp.console import error_text
from qpp.maps import Grid
from qpp.run.checks import _hydra_node, check_artifact_root, check_values, load_maps
from qpp.switches import information_class, switches_on
from qpp.tracking import schema as S


@dataclass
class RunPlan:
    """A validated run: everything known before training starts."""

    grid: Grid
    source: Grid | None
    """The transfer experiment's first-phase map (None for ordinary runs)."""
    target: tracking.Target
    """Where the run is logged (`qpp.tracking.target`: the tracking URI resolved once, the MLflow experiment, the
    artifact location of a new experiment)."""
    key: str
    run_name: str
    params: dict[str, str]
    tags: dict[str, str]
    experiment_id: str | None = None
    """Set by `open_experiment`."""

    @property
    def uri(self) -> str:
        """The tracking URI, resolved (absolute)."""
        return self.target.uri

    @property
    def experiment(self) -> str:
        """The MLflow experiment's name."""
        return self.target.experiment


def prepare(cfg: DictConfig, checked: bool = False, hydra: Any = None) -> RunPlan:
    """The `RunPlan` of `cfg`: its checks (`check_values`, skipped when `checked`: the caller ran them), its maps,
    the tracking URI (resolved here, once), run key, params and tags; no MLflow call. Raises a QppError.
    `hydra` is the job's Hydra config (None: the config's own or Hydra's, if any; `qpp.run.checks.load_maps`)."""
    if not checked:
        check_values(cfg)
    grid, source = load_maps(cfg, hydra=hydra)
    seed = cfg.seed
    try:
        target = tracking.target(cfg)
        key = tracking.run_key(cfg)
        params = tracking.flatten_params(cfg)
    except OmegaConfBaseException as e:
        raise ConfigError(error_text(e)) from None
    if grid.meta:
        params.update(tracking.flatten_params({"map": dict(grid.meta)}))
    preset = str(cfg.algorithm.name)
    commit = tracking.git_commit()
    tags = {
        S.PRESET: preset,
        S.MAP: grid.name,
        S.EXPERIMENT: experiment_label(cfg),
        S.SEED: str(seed),
        S.GIT_COMMIT: commit,
        S.RUN_KEY: key,
        S.VERSION: _version(),
        S.SOURCE_NAME: "pipelines.train",
        S.SOURCE_TYPE: "LOCAL",
        S.USER: _user(),
        S.INFORMATION: information_class(cfg.algorithm),
    }
    if commit != "unknown":
        tags[S.SOURCE_COMMIT] = commit.removesuffix("-dirty")
    tags[S.MAP_DIGEST] = grid.digest()
    if source is not None:
        tags[S.SOURCE_MAP] = source.name
        tags[S.SOURCE_MAP_DIGEST] = source.digest()
    if "family" in grid.meta:
        tags[S.MAP_FAMILY] = str(grid.meta["family"])
    if "perturb.blocks_route" in grid.meta:
        tags[S.BLOCKS_ROUTE] = str(grid.meta["perturb.blocks_route"]).lower()
    tags[S.VARIANT] = variant.variant_id(params, variant.maps_digest(tags[S.MAP_DIGEST], tags.get(S.SOURCE_MAP_DIGEST)))
    label = tags[S.VARIANT_LABEL] = variant.readable_label(params, conf_dir=conf_dir_of(cfg, hydra))
    return RunPlan(grid=grid, source=source, target=target, key=key, run_name=f"{label}-{grid.name}-s{seed}",
                   params=params, tags=tags)


def conf_dir_of(cfg: Any, hydra: Any = None) -> str | None:
    """The conf/ folder the job's config was composed from (Hydra's primary config source: a folder, or the
    installed package), for its variant label; None outside Hydra (the label's default: the checkout's)."""
    node = _hydra_node(cfg, hydra)
    try:
        for source in node.runtime.config_sources if node is not None else ():
            if source.provider == "main" and source.schema == "file":
                return str(source.path)
            if source.provider == "main" and source.schema == "pkg":
                from importlib.resources import files

                return str(files(str(source.path).replace("/", ".")))
    except Exception:  # noqa: BLE001 - a Hydra config without config sources: the default
        return None
    return None


def open_experiment(plan: RunPlan) -> str:
    """Create (once) the store's schema and the plan's MLflow experiment (`qpp.tracking.open_experiment`: once per
    process), check that its artifact folder can be written, and record its id in the plan; the id. A
    TrackingError or OutputError otherwise."""
    tracking.configure_environment()
    experiment_id = tracking.open_experiment(plan.target)
    client = tracking.client(plan.uri)
    check_artifact_root(client, experiment_id, tracking.experiment_artifact_location(plan.target, experiment_id, client))
    plan.experiment_id = experiment_id
    return experiment_id


def experiment_label(cfg: Any) -> str:
    """The experiment config's name (tag qpp.experiment), or ``none`` for a run outside any experiment."""
    experiment = cfg.get("experiment")
    name = experiment.get("name") if experiment is not None and hasattr(experiment, "get") else None
    return str(name) if name else "none"


def _version() -> str:
    import qpp

    version = getattr(qpp, "__version__", None)
    if version is None:  # qpp imported as a namespace package (a stale editable install)
        from importlib.metadata import PackageNotFoundError, version as dist_version

        try:
            version = dist_version("qpp")
        except PackageNotFoundError:
            version = "unknown"
    return str(version)


def _user() -> str:
    try:
        return getpass.getuser()
    except (KeyError, OSError):
        return "unknown"


def run_description(cfg: Any, plan: RunPlan, summary: dict[str, Any] | None = None) -> str:
    """The run's description (tag ``mlflow.note.content``, the run page's About text): preset, switches on and the
    information class (`qpp.switches`), map, seed and, once trained, the outcome."""
    switches = switches_on(cfg.algorithm)
    where = f"on {plan.grid.name}" + (f" after {plan.source.name}" if plan.source is not None else "")
    told = f"information: {information_class(cfg.algorithm)}"
    text = f"{cfg.algorithm.name} ({' '.join(switches) or 'no switches'}; {told}) {where}, seed {cfg.seed}"
    if summary is None:
        return text + ": training"
    e = summary.get(S.EPISODES_TO_CONVERGENCE)
    outcome = (f"converged at episode {e:.0f}" if e is not None and summary.get(S.CONVERGED)
               else f"not converged in {summary.get(S.N_EPISODES, 0):.0f} episodes")
    path, optimal = summary.get(S.PATH_LENGTH), summary.get(S.OPTIMAL_LENGTH)
    if path is not None and math.isfinite(path):
        outcome += f", greedy path {path:.4g} (optimal {optimal:.4g})"
    else:
        outcome += ", greedy path does not reach the goal"
    return f"{text}: {outcome}, {summary.get(S.TRAIN_SECONDS, 0.0):.3g} s of training."
