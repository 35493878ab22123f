"""``python -m pipelines.tune``: tune the baselines with Optuna, one fixed budget for each, and write their tuned
presets (docs/fair-comparisons.md).

    python -m pipelines.tune                          # q, q_pathnum, sspfq, dyna_sspfq, dynaq_classic,
                                                      # prioritized_sweeping: 60 trials x 5 seeds each on env1
    python -m pipelines.tune --presets q sspfq --jobs 2
    python -m pipelines.tune --trials 4 --seeds 2 --store sqlite:////tmp/t.db --out /tmp/tuned   # a small try

Every trial is an MLflow run of the experiment ``tune_<preset>`` (default: the embedded store, mlflow.db at the
root); running the same command again resumes (finished trials are read back, not run again). Then the best
trial's values become ``<out>/tuned_<preset>.yaml`` (default: conf/algorithm/), which experiment ``tuned``
evaluates on the seeds 0..49. A bad argument is one ``error:`` line and exit status 2, before any trial.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from pathlib import Path

from pipelines import cli as shell
from qpp.console import say
from qpp.errors import QppError

EVALUATION_SEEDS = 50
"""Seeds 0..49 evaluate the tuned presets: tuning seeds start above them."""


class TuneError(QppError, ValueError):
    """A user's mistake in the tuning's arguments."""


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    from qpp.tune.protocol import PRESETS, Protocol

    d = Protocol("q")
    p = argparse.ArgumentParser(prog="python -m pipelines.tune", description=__doc__.splitlines()[0])
    p.add_argument("--presets", nargs="+", default=list(PRESETS), help="presets to tune (default: the six)")
    p.add_argument("--trials", type=int, default=d.trials, help=f"trials a preset (default {d.trials})")
    p.add_argument("--seeds", type=int, default=len(d.seeds), help=f"runs a trial (default {len(d.seeds)})")
    p.add_argument("--seed-base", type=int, default=d.seeds[0], help=f"first run seed (default {d.seeds[0]})")
    p.add_argument("--budget", type=int, default=d.budget, help=f"environment steps a run (default {d.budget})")
    p.add_argument("--sampler-seed", type=int, default=d.sampler_seed, help="TPE's seed (default 0)")
    p.add_argument("--map", default=d.map, help=f"map config the trials run on (default {d.map})")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="workers for a trial's seeds")
    p.add_argument("--store", default=None, help="tracking URI (default: the embedded store, mlflow.db)")
    p.add_argument("--out", default=None, help="folder of the tuned presets (default: conf/algorithm/)")
    return p.parse_args(argv)


def check(args: argparse.Namespace, conf: Path) -> Path:
    """TuneError for a bad argument; the output folder, checked writable."""
    from qpp.run.checks import check_writable

    known = sorted(p.stem for p in (conf / "algorithm").glob("*.yaml"))
    for preset in args.presets:
        if preset not in known:
            raise TuneError(f"--presets: no preset {preset!r} in {conf / 'algorithm'}")
        if preset.startswith("tuned_"):
            raise TuneError(f"--presets: {preset} is a tuning's output; tune {preset.removeprefix('tuned_')}")
    for name in ("trials", "seeds", "budget", "jobs"):
        if getattr(args, name) < 1:
            raise TuneError(f"--{name}={getattr(args, name)}: must be >= 1")
    if args.seed_base < EVALUATION_SEEDS:
        raise TuneError(f"--seed-base={args.seed_base}: tuning seeds must not overlap the evaluation seeds "
                        f"0..{EVALUATION_SEEDS - 1}")
    if args.sampler_seed < 0:
        raise TuneError(f"--sampler-seed={args.sampler_seed}: must be >= 0")
    return check_writable(Path(args.out) if args.out else conf / "algorithm", "tuned presets folder")


def main(argv: Sequence[str] | None = None) -> int:
    """Tune each preset of the arguments in turn, then write its tuned preset; the exit status."""
    from qpp.tracking import check_store, resolve_uri
    from qpp.tune.output import best_trial, write_preset
    from qpp.tune.protocol import Protocol
    from qpp.tune.space import search_space
    from qpp.tune.study import compose_base, tune

    args = parse_args(argv)
    conf = shell.conf_dir()
    out = check(args, conf)
    uri = resolve_uri(args.store)
    check_store(uri)
    seeds = tuple(range(args.seed_base, args.seed_base + args.seeds))
    bases = {}
    for preset in args.presets:  # every preset's config checked before the first trial
        draft = Protocol(preset, map=args.map, trials=args.trials, seeds=seeds, budget=args.budget,
                         sampler_seed=args.sampler_seed)
        cfg = compose_base(draft, conf)
        bases[preset] = (Protocol(**{**draft.__dict__, "dims": tuple(search_space(cfg.algorithm))}), cfg)
    for protocol, cfg in bases.values():
        trials = tune(protocol, cfg, uri, args.jobs, say)
        path = write_preset(out, protocol, trials, int(cfg.train.max_episodes))
        best, own = best_trial(trials), next(t for t in trials if t.number == 0)
        print(f"tuned_{protocol.preset}: trial {best.number} of {protocol.trials}, objective {best.objective:.4g} "
              f"(its own values: {own.objective:.4g}) -> {path}", flush=True)
    return 0


if __name__ == "__main__":
    shell.main_block(lambda: shell.run(lambda: main(), hydra_message=shell.plain_hydra_message))
