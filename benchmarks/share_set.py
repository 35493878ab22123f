"""The share-set's step after a goal-reaching episode: numba kernels vs the Python store they replaced, side by side.

    python benchmarks/share_set.py [--repeats 3]

The step is: the episode's single-chain set, then adding its new chains to the share-set (switches C, S, T, E).
Trajectories are recorded from real runs (ladder_08_E on room-32-32-4 and sspfq on env1, seed 0); both paths
replay them in one process and must end with the same share-set (checked). "python" is the store of before
(chain_set's Python wrapper, a blake2b digest per chain, a chain_actions call per chain); "numba" is today's
(`episode_chains` + `ChainStore.add_forest`: one kernel call an episode, as a rule).
"""

from __future__ import annotations

import argparse
import hashlib
import platform
import time
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir

from qpp.config import register_configs
from qpp.learn import train, warmup
from qpp.learn.chains import drop_self_loops, episode_chains
from qpp.learn.chains.kernel import _chain_set_kernel, _forest_chains
from qpp.learn.pieces import share_set
from qpp.learn.pieces.share_set import ChainStore, chain_actions
from qpp.maps import load_map

ROOT = Path(__file__).resolve().parents[1]


class PythonStore:
    """The share-set as it was (qpp before this benchmark): Python per chain."""

    def __init__(self, next_state: np.ndarray, start: int) -> None:
        self._next_state, self._start = next_state, start
        self._seen: set[bytes] = set()
        self._states = np.empty(1024, dtype=np.int64)
        self._actions = np.empty(1024, dtype=np.int64)
        self._offsets = [0]
        self.holding = np.zeros(next_state.shape[0], dtype=np.int64)
        self.n_joining = 0

    def add(self, chains) -> None:
        for chain in chains:
            arr = np.asarray(chain, dtype=np.int64)
            key = hashlib.blake2b(arr.tobytes(), digest_size=16).digest()
            if key in self._seen:
                continue
            self._seen.add(key)
            end = self._offsets[-1]
            need = end + len(arr)
            if need > len(self._states):
                cap = max(need, 2 * len(self._states))
                self._states = np.resize(self._states, cap)
                self._actions = np.resize(self._actions, cap)
            self._states[end:need] = arr
            chain_actions(self._next_state, arr, self._actions[end:need])
            self._offsets.append(need)
            self.holding[arr] += 1
            self.n_joining += int(arr[-1] == self._start)

    def arrays(self):
        end = self._offsets[-1]
        return self._states[:end], self._actions[:end], np.asarray(self._offsets, dtype=np.int64)


def python_chain_set(states) -> list[np.ndarray]:
    """`qpp.learn.chains.chain_set` as it was: Python drops the self-loops and the repeated chains around the kernel."""
    path = np.asarray(drop_self_loops(np.asarray(states, dtype=np.int64).tolist())[::-1], dtype=np.int64)
    flat, offsets = _forest_chains(*_chain_set_kernel(path, int(path.max()) + 1))
    out, seen = [], set()
    for c in range(offsets.shape[0] - 1):
        chain = flat[offsets[c]: offsets[c + 1]]
        if chain.shape[0] >= 2 and chain.tobytes() not in seen:
            seen.add(chain.tobytes())
            out.append(chain)
    return out


def recorded(overrides: list[str]):
    """(tables, the goal-reaching episodes' trajectories) of one run of `overrides`, seed 0."""
    from qpp.env import build_env
    from qpp.learn.loop import plain

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    grid = load_map(cfg.map)
    tables = build_env(grid, plain(cfg.algorithm))
    trajectories = []
    real = share_set.episode_chains

    def record(traj, n):
        trajectories.append(np.array(traj[:n]))
        return real(traj, n)

    share_set.episode_chains = record
    try:
        train(cfg.algorithm, grid, seed=0, train_cfg=cfg.train, convergence_cfg=cfg.convergence, tables=tables)
    finally:
        share_set.episode_chains = real
    return tables, trajectories


def replay_python(tables, trajectories) -> PythonStore:
    store = PythonStore(tables.next_state, tables.start)
    for traj in trajectories:
        store.add(python_chain_set(traj))
    return store


def replay_numba(tables, trajectories) -> ChainStore:
    store = ChainStore(tables.next_state, tables.start)
    for traj in trajectories:
        store.add_forest(*episode_chains(traj, traj.shape[0]))
    return store


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    register_configs()
    warmup()
    print(f"machine: {platform.machine()}, python {platform.python_version()}; best of {args.repeats}")
    print(f"{'run':34s} {'episodes':>8s} {'states':>9s} {'chains':>7s} {'python ms':>9s} {'numba ms':>9s} {'ratio':>6s}")
    for label, overrides in (("ladder_08_E, room-32-32-4", ["algorithm=q", "ablation=ladder_08_E", "map=room-32-32-4"]),
                             ("sspfq, env1", ["algorithm=sspfq", "map=env1"])):
        tables, trajectories = recorded(overrides)
        best = {}
        for name, replay in (("python", replay_python), ("numba", replay_numba)):
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                store = replay(tables, trajectories)
                times.append(time.perf_counter() - t0)
            best[name] = (min(times), store)
        (tp, py), (tn, nb) = best["python"], best["numba"]
        same = all(np.array_equal(a, b) for a, b in zip(py.arrays(), nb.arrays()))
        same = same and np.array_equal(py.holding, nb.holding) and py.n_joining == nb.n_joining
        assert same, "the two stores differ"
        print(f"{label:34s} {len(trajectories):8d} {sum(t.shape[0] for t in trajectories):9d} {len(nb):7d} "
              f"{tp * 1e3:9.1f} {tn * 1e3:9.1f} {tp / tn:5.1f}x")
    print("(the same share-set from both: states, actions, offsets, per-state chain counts and start-goal chains)")


if __name__ == "__main__":
    main()
