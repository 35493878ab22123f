"""The SQ sweep over the share-set (switch S): today's kernel against the row-scanning one it replaced, side by side.

    python benchmarks/sq_sweep.py [--sizes 32,64,128] [--updates 20000000] [--repeats 3] [--preset sspfq]

For each size, one run of the preset on the scaling experiment's random map of that side (seed 0) is trained until
its update budget (--updates), and the share-set and Q table of its last SQ sweep are kept. Both kernels then
sweep that share-set from copies of that Q table, --repeats times each, alternating: "row scan" is the kernel of
before (`share_set.sq_pairs`: `q_update` a pair, max_a Q(later, a) by a pass over the later state's row), "kept max" is
`qpp.learn.pieces.share_set.sq_update` (each row's maximum kept exact). Prints the share-set's size, both kernels'
median updates per second, their ratio, and whether the two Q tables are equal bit for bit (they must be).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from pathlib import Path

from hydra import compose, initialize_config_dir

from qpp.config import register_configs
from qpp.learn import train, warmup
from qpp.learn.pieces import share_set
from qpp.maps import load_map

ROOT = Path(__file__).resolve().parents[1]


row_scan = share_set.sq_pairs
"""The SQ sweep as it was: `q_update` on every pair (its target scans the later state's row)."""


def last_sweep(size: int, updates: int, preset: str):
    """(Q before, update, states, actions, offsets, observed rewards, free cells) of the run's last SQ sweep."""
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=["experiment=scaling", f"algorithm={preset}", f"map.random.size={size}",
                                           "seed=0", f"train.max_total_updates={updates}"])
    grid = load_map(cfg.map)
    kept = {}
    real = share_set._sq

    def spy(run, store):
        states, actions, offsets = store.arrays()
        kept.update(Q=run.Q.copy(), u=run.episode_update(), states=states.copy(), actions=actions.copy(),
                    offsets=offsets.copy(), obs=run.mem.obs_reward.copy())
        return real(run, store)

    share_set._sq = spy
    try:
        train(cfg.algorithm, grid, seed=0, train_cfg=cfg.train, convergence_cfg=cfg.convergence)
    finally:
        share_set._sq = real
    return kept, grid.n_free


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="32,64,128")
    parser.add_argument("--updates", type=int, default=20_000_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--preset", default="sspfq")
    args = parser.parse_args()
    register_configs()
    warmup()
    print(f"python {platform.python_version()}, {platform.machine()}; preset {args.preset}, run budget "
          f"{args.updates:,} updates, median of {args.repeats} sweeps each, alternating")
    print(f"{'size':>5} {'free':>6} {'chains':>9} {'pairs':>11} {'row scan /s':>12} {'kept max /s':>12} "
          f"{'ratio':>6}  equal")
    for size in (int(s) for s in args.sizes.split(",")):
        k, free = last_sweep(size, args.updates, args.preset)
        n = len(k["offsets"]) - 1
        times = {"row scan": [], "kept max": []}
        results = {}
        for _ in range(args.repeats):
            for name, fn in (("row scan", row_scan), ("kept max", share_set.sq_update)):
                Q = k["Q"].copy()
                t0 = time.perf_counter()
                done = fn(Q, k["u"], k["states"], k["actions"], k["offsets"], 0, n, k["obs"])
                times[name].append(time.perf_counter() - t0)
                results[name] = Q
        old, new = (done / statistics.median(times[x]) for x in ("row scan", "kept max"))
        equal = results["row scan"].tobytes() == results["kept max"].tobytes()
        print(f"{size:>5} {free:>6} {n:>9,} {done:>11,} {old / 1e6:>10.1f} M {new / 1e6:>10.1f} M "
              f"{new / old:>5.2f}x  {'yes' if equal else 'NO'}")


if __name__ == "__main__":
    main()
