"""A preset's tuning (`tune`): its trials, run one after another, each an MLflow run of the experiment
``tune_<preset>``; the store is the study's memory, so running the same tuning again resumes it.

Every trial is rebuilt from the store before the next is proposed: the FINISHED runs tagged with the protocol's
digest, in trial order, become Optuna trials of an in-memory study, and the protocol's sampler for trial k
proposes trial k (`qpp.tune.protocol`). A trial's seeds may run on parallel workers (joblib); its MLflow run is
written once they are all done, so an interrupted trial leaves nothing and is run again. On SQLite one tuning of a
preset runs at a time (a lock beside the store); a second waits for it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from qpp.tracking import schema
from qpp.tune.protocol import Protocol, Score, score
from qpp.tune.space import distributions, own_values, set_values

__all__ = ["Trial", "compose_base", "run_seed", "trials_in_store", "tune"]

PROTOCOL_TAG = schema.TUNE_PROTOCOL
"""Tag of a trial's run: the protocol's digest."""
TRIAL_PARAM = "tune.trial"
"""Param of a trial's run: its number (0: the preset's own values)."""


@dataclass(frozen=True)
class Trial:
    """A finished trial, as the store holds it."""

    number: int
    values: dict[str, Any]
    """The tuned keys (under ``algorithm``) and their values."""
    objective: float
    run_id: str = ""


def compose_base(protocol: Protocol, conf_dir: Path) -> Any:
    """The preset's composed config on the protocol's map with its step budget, checked as a job's config
    (ConfigError, MapError); Hydra's compose API on `conf_dir`."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from qpp.config import register_configs
    from qpp.run.checks import check_config

    register_configs()
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(Path(conf_dir).absolute()), version_base="1.3"):
        cfg = compose("config", overrides=[f"algorithm={protocol.preset}", f"map={protocol.map}",
                                           f"train.max_total_steps={protocol.budget}"])
    check_config(cfg)
    return cfg


def run_seed(config: dict[str, Any], seed: int) -> dict[str, Any]:
    """One run of a trial (a worker's job): the plain composed `config` trained with `seed`."""
    from omegaconf import OmegaConf

    from qpp.learn import train, warmup
    from qpp.maps import load_map

    warmup()
    cfg = OmegaConf.create(config)
    r = train(cfg.algorithm, load_map(cfg.map), seed, cfg.train, cfg.convergence)
    return {"seed": seed, "episodes": r.episodes_to_convergence if r.converged else None,
            schema.ENV_STEPS: r.env_steps, "updates": r.q_updates + r.planning_updates, "seconds": r.train_seconds}


def _run_trial(cfg: Any, seeds: tuple[int, ...], jobs: int) -> list[dict[str, Any]]:
    from omegaconf import OmegaConf

    config = OmegaConf.to_container(cfg, resolve=True)
    if jobs <= 1 or len(seeds) == 1:
        return [run_seed(config, s) for s in seeds]
    from joblib import Parallel, delayed

    return list(Parallel(n_jobs=min(jobs, len(seeds)))(delayed(run_seed)(config, s) for s in seeds))


def trials_in_store(c: Any, experiment_id: str, protocol: Protocol) -> list[Trial]:
    """The protocol's FINISHED trials of the experiment, by trial number (the first run of a number if two)."""
    from mlflow.entities import ViewType

    dims = {d.key: d.kind for d in protocol.dims}
    found: dict[int, Trial] = {}
    runs = c.search_runs([experiment_id], filter_string=f"tags.`{PROTOCOL_TAG}` = '{protocol.digest()}' and "
                         "attributes.status = 'FINISHED'", run_view_type=ViewType.ACTIVE_ONLY, max_results=5000,
                         order_by=["attributes.start_time ASC"])
    for run in runs:
        params, metrics = run.data.params, run.data.metrics
        try:
            k = int(params[TRIAL_PARAM])
            values = {key: kind(params[f"algorithm.{key}"]) if kind is float else int(params[f"algorithm.{key}"])
                      for key, kind in dims.items()}
            objective = float(metrics[schema.TUNE_OBJECTIVE])
        except (KeyError, ValueError):
            continue
        found.setdefault(k, Trial(k, values, objective, run.info.run_id))
    return [found[k] for k in sorted(found) if k < protocol.trials]


def _propose(protocol: Protocol, done: list[Trial], own: dict[str, Any]) -> dict[str, Any]:
    """Trial len(done)'s values: the preset's own for trial 0, else TPE's from the trials before."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    dists = distributions(list(protocol.dims))
    k = len(done)
    study = optuna.create_study(direction="minimize", sampler=protocol.sampler(k))
    for t in done:
        study.add_trial(optuna.trial.create_trial(params=t.values, distributions=dists, value=t.objective))
    if k == 0:
        study.enqueue_trial(own)
    return dict(study.ask(dists).params)


def _log_trial(c: Any, experiment_id: str, protocol: Protocol, k: int, values: dict[str, Any], s: Score,
               runs: list[dict[str, Any]]) -> str:
    from mlflow.entities import RunStatus

    from qpp.tracking import git_commit, log_metrics, log_params

    seeds = ",".join(str(x) for x in protocol.seeds)
    note = (f"{protocol.preset}, tuning trial {k} on {protocol.map} ({'its own values' if k == 0 else 'TPE'}): "
            f"objective {s.objective:.4g} ({s.converged}/{s.runs} converged; seeds {seeds})")
    run = c.create_run(experiment_id, run_name=f"{protocol.preset}-trial{k:02d}",
                       tags={PROTOCOL_TAG: protocol.digest(), schema.PRESET: protocol.preset, schema.MAP: protocol.map,
                             schema.EXPERIMENT: protocol.experiment, schema.GIT_COMMIT: git_commit(),
                             schema.NOTE: note})
    params = {TRIAL_PARAM: str(k), "tune.seeds": seeds, "tune.budget": str(protocol.budget),
              "tune.penalty": repr(protocol.penalty), "tune.sampler_seed": str(protocol.sampler_seed),
              "tune.trials": str(protocol.trials), **{f"algorithm.{key}": repr(v) for key, v in values.items()}}
    log_params(c, run.info.run_id, params)
    metrics = {schema.TUNE_OBJECTIVE: s.objective, schema.CONVERGED: s.converged, schema.TUNE_RUNS: s.runs,
               schema.ENV_STEPS: s.env_steps, schema.TUNE_UPDATES: s.updates, schema.TRAIN_SECONDS: s.seconds,
               **({schema.TUNE_MEAN_CONVERGED: s.mean_converged} if not math.isnan(s.mean_converged) else {}),
               **{f"{schema.TUNE_EPISODES_SEED_PREFIX}{r['seed']}": r["episodes"] for r in runs
                  if r["episodes"] is not None}}
    log_metrics(c, run.info.run_id, metrics)
    c.set_terminated(run.info.run_id, RunStatus.to_string(RunStatus.FINISHED))
    return run.info.run_id


def tune(protocol: Protocol, cfg: Any, uri: str, jobs: int = 1,
         say: Callable[[str], None] = lambda line: None) -> list[Trial]:
    """Run the protocol's missing trials of the preset (composed config `cfg`, `compose_base`) into the store at
    `uri`; return every trial of the protocol, by number."""
    from qpp.tracking import client, ensure_experiment, sqlite_path
    from qpp.tracking.store import file_lock

    own = own_values(cfg.algorithm, list(protocol.dims))
    experiment_id = ensure_experiment(uri, protocol.experiment)
    c = client(uri)
    db = sqlite_path(uri)
    lock = file_lock(Path(f"{db}-leases") / f"{protocol.experiment}.lock") if db is not None else nullcontext()
    with lock:
        done = trials_in_store(c, experiment_id, protocol)
        if done:
            say(f"tune {protocol.preset}: {len(done)} of {protocol.trials} trials in the store (experiment "
                f"{protocol.experiment}), {protocol.trials - len(done)} to run")
        while len(done) < protocol.trials:
            k = len(done)
            values = _propose(protocol, done, own)
            runs = _run_trial(set_values(cfg, values), protocol.seeds, jobs)
            s = score(runs, int(cfg.train.max_episodes), protocol.penalty)
            run_id = _log_trial(c, experiment_id, protocol, k, values, s, runs)
            done.append(Trial(k, values, s.objective, run_id))
            best = min(done, key=lambda t: (t.objective, t.number))
            say(f"tune {protocol.preset}: trial {k + 1}/{protocol.trials}: objective {s.objective:.2f} "
                f"({s.converged}/{s.runs} converged), best {best.objective:.2f} (trial {best.number})")
    return done
