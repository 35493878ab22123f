"""Tests of qpp.maps.generated and qpp.maps.perturb and the map families built on it: perturbations of env1 (a family of env2 for Table 4),
generated maps of the Moving AI kinds with bucketed start-goal pairs, and a folder of the user's own Moving AI
files swept by ``maps.dir``."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from omegaconf import OmegaConf

from conftest import CONF_DIR, compose_config, run_pipeline
from qpp.maps.generated import (BUCKET_WIDTH, N_PAIRS, generate, generated_blocked, largest_component,
                                octile_distances, pair_buckets)
from qpp.maps import PACKAGED_MAPS, Grid, MapError, load_map
from qpp.maps import astar_octile, bfs, perturb

ENV1 = load_map(OmegaConf.load(CONF_DIR / "map" / "env1.yaml"))
ENV1_BFS = bfs(ENV1)


def windows(free: np.ndarray, k: int) -> np.ndarray:
    """True where the k x k window whose top-left corner is there is entirely free."""
    h, w = free.shape
    out = np.ones((h - k + 1, w - k + 1), dtype=bool)
    for dr in range(k):
        for dc in range(k):
            out &= free[dr:h - k + 1 + dr, dc:w - k + 1 + dc]
    return out


def route_cells_blocked(grid: Grid, base: Grid) -> bool:
    """Reference for meta 'perturb.blocks_route': does every shortest 4-move route of `base` cross a cell that
    `grid` blocks? Counted with BFS distance fields: a cell is on some shortest route iff d(s, c) + d(c, g) = L."""
    def field(src):
        d = np.full(base.blocked.shape, np.inf)
        d[src] = 0
        frontier = [src]
        while frontier:
            nxt = []
            for cell in frontier:
                for a in range(4):
                    n = base.step(cell, a)
                    if d[n] == np.inf:
                        d[n] = d[cell] + 1
                        nxt.append(n)
            frontier = nxt
        return d

    ds, dg = field(base.start), field(base.goal)
    length = ds[base.goal]
    on_route = (ds + dg == length) & ~base.blocked
    newly = grid.blocked & ~base.blocked
    # all routes blocked iff the route cells minus the newly blocked ones no longer join start and goal
    keep = on_route & ~newly
    seen, frontier = {base.start}, [base.start]
    while frontier:
        cell = frontier.pop()
        for a in range(4):
            n = base.step(cell, a)
            if keep[n] and n not in seen and ds[n] == ds[cell] + 1:
                seen.add(n)
                frontier.append(n)
    return base.goal not in seen


# --------------------------------------------------------------------------------------------------
# perturbations


def test_perturb_is_deterministic_and_seeds_differ():
    """The same seed gives the same cells, bit for bit; the 20 seeds of table4_family give 20 different maps."""
    a, b = perturb(ENV1, 3, 2), perturb(ENV1, 3, 2)
    assert np.array_equal(a.blocked, b.blocked) and a.meta == b.meta and a.name == b.name == "env1-c2-s3"
    maps = {perturb(ENV1, s, 2).blocked.tobytes() for s in range(20)}
    assert len(maps) == 20


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), cells=st.integers(1, 4))
def test_perturb_acceptance_rule_holds(seed, cells):
    """Exactly `cells` cells differ from env1, never start or goal; the goal stays reachable; env1's BFS path is
    broken or the optimal length changed; the meta says which cells and whether every env1 route is blocked."""
    g = perturb(ENV1, seed, cells)
    diff = np.argwhere(g.blocked != ENV1.blocked)
    assert len(diff) == cells
    changed = {tuple(int(x) for x in d) for d in diff}
    assert ENV1.start not in changed and ENV1.goal not in changed
    plan = bfs(g)
    assert plan is not None
    path_broken = any(g.blocked[c] for c in ENV1_BFS.path)
    assert path_broken or plan.length != ENV1_BFS.length
    listed = {}
    for item in g.meta["perturb.changed"].split(";"):
        rc, sign = item.split(":")
        r, c = (int(x) for x in rc.split(","))
        listed[(r, c)] = sign
    assert set(listed) == changed
    assert all((sign == "-") == bool(g.blocked[c]) for c, sign in listed.items())
    assert g.meta["perturb.length"] == plan.length and g.meta["perturb.base_length"] == ENV1_BFS.length == 38
    assert g.meta["perturb.blocks_route"] == route_cells_blocked(g, ENV1)


def test_perturb_blocks_route_flag_takes_both_values_on_the_family():
    """Over table4_family's 20 perturbations both kinds of change occur (blocking env1's route and not)."""
    flags = [perturb(ENV1, s, 2).meta["perturb.blocks_route"] for s in range(20)]
    assert any(flags) and not all(flags)


def test_perturb_bad_arguments_are_one_line_errors():
    """Cells out of range or a negative seed name the key."""
    for args, key in (((0, 0), "map.perturb.cells"), ((-1, 2), "map.perturb.seed"), ((0, 400), "map.perturb.cells")):
        with pytest.raises(MapError, match=key):
            perturb(ENV1, *args)


def test_env1_perturbed_config_and_table4_family_experiment():
    """map=env1_perturbed composes from env1's layout; table4_family sweeps 20 perturbations x q, dyna_q x 20
    seeds with env1 as the transfer source, like table4."""
    cfg = compose_config(["map=env1_perturbed", "map.perturb.seed=5"])
    grid = load_map(cfg.map)
    ref = perturb(ENV1, 5, 2)
    assert np.array_equal(grid.blocked, ref.blocked) and grid.name == "env1_perturbed-c2-s5"
    fam = compose_config(["experiment=table4_family"], return_hydra_config=True)
    params = dict(fam.hydra.sweeper.params)
    assert params == {"algorithm": "q,dyna_q", "map.perturb.seed": "range(0,20)", "seed": "range(0,20)"}
    assert fam.experiment.transfer.source.name == "env1" and fam.map.perturb.cells == 2


# --------------------------------------------------------------------------------------------------
# generated maps


@pytest.mark.parametrize("kind, opts", [("maze", {"corridor": 1}), ("maze", {"corridor": 2}), ("rooms", {}),
                                        ("random", {"density": 0.2})])
def test_generate_is_deterministic(kind, opts):
    """Same arguments, same map and pair; another seed, another map."""
    a, b = generate(kind, 24, 5, 2, **opts), generate(kind, 24, 5, 2, **opts)
    assert np.array_equal(a.blocked, b.blocked) and (a.start, a.goal, a.name) == (b.start, b.goal, b.name)
    assert not np.array_equal(a.blocked, generate(kind, 24, 6, 2, **opts).blocked)


@pytest.mark.parametrize("corridor", [1, 2])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_maze_corridors_have_the_asked_width_and_connect(corridor, seed):
    """Width 1: no 2 x 2 free square. Width 2: every free cell lies in a 2 x 2 free square, and no 3 x 3 one.
    A perfect maze: every free cell in one component, and (a tree of cells) free cells - 1 = adjacencies // 1
    for width 1."""
    blocked = generated_blocked("maze", 33, seed, corridor=corridor)
    free = ~blocked
    assert not windows(free, corridor + 1).any()
    if corridor == 2:
        covered = np.zeros_like(free)
        for r, c in np.argwhere(windows(free, 2)):
            covered[r:r + 2, c:c + 2] = True
        assert np.array_equal(covered, free)
    assert largest_component(blocked).sum() == free.sum()
    if corridor == 1:  # a spanning tree of cells: edges = nodes - 1
        edges = int((free[1:, :] & free[:-1, :]).sum() + (free[:, 1:] & free[:, :-1]).sum())
        assert edges == free.sum() - 1


def test_rooms_have_square_rooms_and_one_cell_doors():
    """Rooms of 3 x 3 free cells on a 4-cell period, walls between them free only at one-cell doors, all rooms
    reachable."""
    blocked = generated_blocked("rooms", 32, 4, room=3)
    free = ~blocked
    m = 31 // 4
    for i in range(m):
        for j in range(m):
            r, c = 1 + 4 * i, 1 + 4 * j
            assert free[r:r + 3, c:c + 3].all()
            if j + 1 < m:
                assert free[r:r + 3, c + 3].sum() <= 1  # the wall to the right: at most one door
            if i + 1 < m:
                assert free[r + 3, c:c + 3].sum() <= 1
    assert not free[::4, ::4].any()  # wall crossings
    assert largest_component(blocked).sum() == free.sum()


@pytest.mark.parametrize("density", [0.1, 0.2, 0.3])
@pytest.mark.parametrize("size", [16, 32, 64])
def test_random_density_within_one_percent(density, size):
    """A random map blocks round(density size^2) cells: within 1 % of the asked density (here exact to a cell)."""
    blocked = generated_blocked("random", size, 11, density=density)
    assert blocked.sum() == round(density * size * size)
    assert abs(blocked.mean() - density) < 0.01


@pytest.mark.parametrize("kind, opts", [("maze", {"corridor": 1}), ("maze", {"corridor": 2}), ("rooms", {}),
                                        ("random", {"density": 0.3})])
@pytest.mark.parametrize("seed", [0, 1])
def test_pairs_are_reachable_in_the_largest_component_and_respect_buckets(kind, opts, seed):
    """Each of the 5 pairs lies in the largest component, its octile optimal length (checked by A*) lies in its
    bucket [4b, 4b + 4), the buckets are the evenly spread ones, and the 5 pairs differ."""
    pairs = [generate(kind, 32, seed, i, moves=8, **opts) for i in range(N_PAIRS)]
    comp = largest_component(pairs[0].blocked)
    top = None
    for i, g in enumerate(pairs):
        assert comp[g.start] and comp[g.goal]
        length = astar_octile(g).length
        assert length == pytest.approx(g.meta["pair.octile_length"])
        b = g.meta["pair.bucket"]
        assert BUCKET_WIDTH * b <= length + 1e-9 < BUCKET_WIDTH * (b + 1)
        if i == N_PAIRS - 1:
            top = b
    d = octile_distances(pairs[0].blocked, pairs[-1].start)
    assert top == int(np.max(d[np.isfinite(d)]) // BUCKET_WIDTH)  # the last pair is in the largest bucket
    assert [g.meta["pair.bucket"] for g in pairs] == pair_buckets(top)
    assert len({(g.start, g.goal) for g in pairs}) == N_PAIRS
    g4 = generate(kind, 32, seed, 2, moves=4, **opts)  # the pair does not depend on the move set
    assert (g4.start, g4.goal) == (pairs[2].start, pairs[2].goal) and g4.moves == 4


def test_octile_distances_match_astar():
    """The distance field agrees with A* from the same start, on a maze with 8 moves."""
    g = generate("maze", 24, 3, 1, corridor=2, moves=8)
    d = octile_distances(g.blocked, g.start)
    rng = np.random.default_rng(0)
    free = np.argwhere(~g.blocked)
    for r, c in free[rng.choice(len(free), 15, replace=False)]:
        if (r, c) != g.start:
            assert d[r, c] == pytest.approx(astar_octile(g.with_start_goal(g.start, (r, c))).length)


def test_pair_buckets_spread_evenly():
    """Hand-worked: largest bucket 9 gives buckets 1, 3, 5, 7, 9; largest 1 gives five pairs in bucket 1."""
    assert pair_buckets(9) == [1, 3, 5, 7, 9]
    assert pair_buckets(1) == [1] * 5
    assert pair_buckets(0) == [1] * 5


def test_generated_config_and_names():
    """map=generated composes and loads; names tell kinds, widths, sizes, seeds and pairs apart."""
    cfg = compose_config(["map=generated", "map.kind=maze", "map.corridor=2", "map.size=24", "map.seed=7",
                          "map.pair=3", "map.moves=8"])
    g = load_map(cfg.map)
    assert g.name == "maze2-24-s7-p3" and g.meta["family"] == "maze2-24-s7" and g.moves == 8
    names = {load_map(compose_config(["map=generated", f"map.kind={k}", f"map.pair={p}", "map.size=16"]).map).name
             for k in ("maze", "rooms", "random") for p in (0, 1)}
    assert len(names) == 6


@pytest.mark.parametrize("kind, override, key", [
    ("maze", "map.kind=cave", "map.kind"), ("maze", "map.corridor=3", "map.corridor"),
    ("maze", "map.pair=5", "map.pair"), ("random", "map.density=0.9", "map.density"),
    ("maze", "map.size=3", "map.size"), ("rooms", "map.room=0", "map.room")])
def test_generated_bad_values_name_the_key(kind, override, key):
    """A bad generator value is a one-line MapError naming its key."""
    cfg = compose_config(["map=generated", f"map.kind={kind}", override])
    with pytest.raises(MapError, match=key) as info:
        load_map(cfg.map)
    assert "\n" not in str(info.value)


# --------------------------------------------------------------------------------------------------
# a folder of Moving AI files (maps.dir)


def maps_folder(tmp_path: Path) -> Path:
    """Two Moving AI maps (copies of packaged ones, one renamed with a space) with their .map.scen files."""
    folder = tmp_path / "my maps"
    folder.mkdir()
    shutil.copyfile(PACKAGED_MAPS / "empty-8-8.map", folder / "a.map")
    shutil.copyfile(PACKAGED_MAPS / "empty-8-8-even-1.scen", folder / "a.map.scen")
    shutil.copyfile(PACKAGED_MAPS / "maze-32-32-2.map", folder / "b maze.map")
    shutil.copyfile(PACKAGED_MAPS / "maze-32-32-2-even-1.scen", folder / "b maze.map.scen")
    return folder


def test_expand_maps_dir_sweeps_the_folder(tmp_path):
    """maps.dir replaces the sweep's map overrides by map=movingai_dir and a map.file sweep over the folder's
    files; map.pair becomes map.scen_sample; map.moves and the other keys are kept; each job composes and
    loads the file with its own .scen."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from qpp.sweep import expand_maps_dir

    folder = maps_folder(tmp_path)
    cfg = OmegaConf.create({"maps": {"dir": str(folder)}})
    args = ["map=generated", "map.kind=maze,rooms", "map.pair=range(0,3)", "map.moves=4,8", "seed=0,1"]
    out = expand_maps_dir(cfg, args)
    parsed = {}
    for o in OverridesParser.create().parse_overrides(out):
        values = o.sweep_iterator() if o.is_sweep_override() else [o.value()]
        parsed[o.key_or_group] = [str(getattr(v, "text", v)) for v in values]
    assert parsed == {"map": ["movingai_dir"], "map.file": [str(folder / "a.map"), str(folder / "b maze.map")],
                      "map.moves": ["4", "8"], "seed": ["0", "1"], "map.scen_sample": ["0", "1", "2"],
                      **{f"map.{k}": ["None"] for k in ("layout", "random", "kind", "perturb")}}
    assert expand_maps_dir(OmegaConf.create({"maps": {"dir": None}}), args) == args
    grid = load_map(compose_config(["map=movingai_dir", f"map.file={folder / 'b maze.map'}",
                                    "map.scen_sample=1"]).map)
    ref = load_map(compose_config(["map=maze-32-32-2", "map.scen_index=null", "map.scen_sample=1"]).map)
    assert (grid.start, grid.goal, grid.optimal_length) == (ref.start, ref.goal, ref.optimal_length)
    assert grid.name.startswith("b maze-scen") and grid.meta["family"] == "b maze"


def test_expand_maps_dir_missing_empty_or_without_scen(tmp_path):
    """A missing folder, one without .map files, or a map without its .scen: one line naming maps.dir."""
    from qpp.config import ConfigError
    from qpp.sweep import expand_maps_dir

    (tmp_path / "empty").mkdir()
    lonely = tmp_path / "lonely"
    lonely.mkdir()
    shutil.copyfile(PACKAGED_MAPS / "empty-8-8.map", lonely / "x.map")
    for folder, words in ((tmp_path / "nope", "no such folder"), (tmp_path / "empty", "no .map files"),
                          (lonely, "x.map has no scenario file x.map.scen")):
        with pytest.raises(ConfigError, match="maps.dir") as info:
            expand_maps_dir(OmegaConf.create({"maps": {"dir": str(folder)}}), [])
        assert words in str(info.value) and "\n" not in str(info.value)


@pytest.mark.slow
def test_maps_dir_sweep_end_to_end(tmp_path):
    """``-m maps.dir=DIR map.pair=0,1`` runs 2 files x 2 scenarios; a missing folder is one line, exit 2, no run;
    maps.dir without -m is refused the same way."""
    from conftest import all_runs

    folder = maps_folder(tmp_path)
    uri = f"sqlite:///{tmp_path}/store/mlflow.db"
    proc = run_pipeline(["-m", f"maps.dir={folder}", "map.pair=0,1", "train.max_episodes=20",
                         f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path}/sweep"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = all_runs(uri)
    assert sorted(r.data.tags["qpp.map_family"] for r in runs) == ["a", "a", "b maze", "b maze"]
    for args in (["-m", f"maps.dir={tmp_path}/nope"], [f"maps.dir={folder}"]):
        bad = run_pipeline([*args, f"tracking.uri=sqlite:///{tmp_path}/bad.db"], cwd=tmp_path)
        assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0, bad.stderr
        assert bad.stderr.startswith("error: config key maps.dir=")
    assert not (tmp_path / "bad.db").exists() or not all_runs(f"sqlite:///{tmp_path}/bad.db")
