"""Config schemas: one dataclass per config node, each field with a one-line docstring.

The YAML files under ``conf/`` hold only values; these dataclasses give them types (Hydra rejects a switch
given a value of the wrong type) and :func:`validate` adds the range checks, so that a bad config is
refused with a one-line error naming the key before any run starts.

Paper parameters (Chen & Wang, section 7.1) are the defaults; SPEC sections 3-4 say how each is read.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Optional

from omegaconf import DictConfig, OmegaConf

from qpp.errors import QppError


class ConfigError(QppError, ValueError):
    """A user's mistake in a config: one line naming the key."""


@dataclass
class RewardsConfig:
    move: float = -1.0
    """Reward of a normal move (paper Eq. 11)."""
    collide: float = -2.0
    """Reward of a move into an obstacle or off the grid; the agent stays (paper Eq. 11)."""
    goal: float = 10.0
    """Reward on reaching the goal, which terminates the episode (paper Eq. 11)."""


@dataclass
class EpsilonConfig:
    schedule: str = "inverse"
    """'inverse' (epsilon = initial / episode, the paper's baseline), 'constant', or 'pathnum' (switch E, Eq. 8)."""
    initial: float = 1.0
    """Epsilon of episode 1 (and the constant value for 'constant')."""
    step_renew: float = 0.05
    """E: step of the path-number update (Eq. 8)."""
    n_min: int = 10
    """E: fewer start-goal chains than this raise epsilon (Eq. 8)."""
    n_max: int = 50
    """E: at least this many start-goal chains lower epsilon (Eq. 8)."""
    f_e: float = 50.0
    """E: exploration factor; larger means slower decrease (Eq. 8)."""
    mid: str = "hold"
    """E between n_min and n_max: 'hold' epsilon (SPEC 4 E) or 'inverse' (initial / episode, which Eq. 8 then adjusts; SPEC 8)."""
    count: str = "chains"
    """E's n: 'chains' (distinct start-goal chains of the share-set) or 'episodes' (goal-reaching episodes that added one; SPEC 8)."""


@dataclass
class LearningRateConfig:
    schedule: str = "constant"
    """'constant' (alpha) or 'paper' (switch L: lambda_a / episode^(1/5), Eq. 1)."""
    lambda_a: float = 0.35
    """L: the constant of Eq. 1."""


@dataclass
class BacktrackConfig:
    enabled: bool = False
    """B: single-chain backtracking (paper 2.1)."""
    when: str = "step"
    """'step' (after every step, the paper; O(T^2) an episode) or 'episode' (one sweep at the end)."""


@dataclass
class ChainsConfig:
    enabled: bool = False
    """C: SQ update over the episode's single-chain set (paper 3.1-3.2)."""
    share: bool = False
    """S: update over the shared single-chain library of all episodes instead (paper 3.3)."""


@dataclass
class SubtargetsConfig:
    enabled: bool = False
    """T: sub-targets from the shared library (paper 3.4, Eq. 2-3)."""
    start_episode: int = 10
    """T: sub-targets are computed after this episode and every later one."""
    value_th: float = 0.9
    """T: a state in at least this fraction of library chains is a sub-target (Eq. 2)."""
    basic_reward: float = 1.0
    """T: bonus basic_reward / d^(1/10) on first entering a sub-target in an episode (Eq. 3)."""
    potential: bool = False
    """PT: the sub-target potential field of paper 4.2 (Eq. 6-7), once per new sub-target."""


@dataclass
class ApfConfig:
    enabled: bool = False
    """P: potential-field initial Q table (paper 4.1, Eq. 4-5)."""
    per: str = "state"
    """'state' (every action of s gets the value of s, the paper) or 'successor' (the value of the cell it leads to)."""
    C_sc: float = 40.0
    """P, PT: the constant of Eq. 4 and Eq. 6-7."""
    p_f: float = 1.0 / 30.0
    """P: attraction gain of Eq. 4 (subtracted: see SPEC 4.1)."""
    m: float = 2.0
    """P: exponent of the distance in Eq. 4."""
    p_r: float = 6.0
    """P: repulsion gain of Eq. 5 (subtracted: see SPEC 4.1)."""
    d_0: float = 3.0
    """P: range of the obstacle repulsion (Eq. 5)."""
    metric: str = "euclidean"
    """P, PT: d in Eq. 4 (attraction) and Eq. 6-7: 'euclidean' (the paper) or 'geodesic' (shortest path, issue 15)."""


@dataclass
class DistanceRewardConfig:
    enabled: bool = False
    """R: distance-based reward and discount (paper 5.2, Eq. 9-10)."""
    k_d: float = 0.5
    """R: reward -k_d * d(s_new, goal) for a move that does not reach the goal (Eq. 9)."""
    C_gamma: float = 0.98
    """R: gamma(s_new) = C_gamma - k_gamma * d(s_new, goal), clipped to [0, 1] (Eq. 10)."""
    k_gamma: float = 1.0 / 30.0
    """R: slope of Eq. 10."""
    gamma_clip: bool = True
    """R: clip Eq. 10's gamma to [0, 1] (SPEC 4 R); false keeps it as printed, negative beyond C_gamma / k_gamma (SPEC 8)."""
    metric: str = "euclidean"
    """R: d(s, goal) in Eq. 9-10 and in Phi: 'euclidean' (the paper) or 'geodesic' (shortest path; issue 15)."""
    form: str = "paper"
    """R: 'paper' (Eq. 9-10) or 'shaping' (Eq. 11 + gamma Phi(s') - Phi(s), Phi = -k_phi d, fixed gamma; issue 15)."""
    k_phi: float = 1.0
    """R, form=shaping: gain of the potential Phi(s) = -k_phi d(s, goal)."""


@dataclass
class Dyna2Config:
    enabled: bool = False
    """D: the modified Dyna-2 with the known model (paper 6, Algorithm 6.1)."""
    rollouts: int = 2
    """D: simulated rollouts from the current state before each real action (our choice; paper silent)."""
    depth: int = 10
    """D: maximum steps of one rollout (our choice; paper silent)."""


@dataclass
class ModelConfig:
    kind: str = "none"
    """Classical model-based planning: 'none', 'dynaq' (Sutton & Barto 8.2) or 'prioritized' (8.4)."""
    n: int = 5
    """Planning updates per real step."""
    theta: float = 1e-4
    """Prioritized sweeping: priority threshold."""


@dataclass
class TracesConfig:
    enabled: bool = False
    """Watkins's Q(lambda) with replacing traces, cut on exploratory actions (Sutton & Barto 12.10)."""
    lam: float = 0.9
    """Trace decay lambda."""


@dataclass
class CountBonusConfig:
    enabled: bool = False
    """X: count-based exploration bonus beta / sqrt(n(s, a)) on each real step's reward (beyond the paper; MBIE-EB)."""
    beta: float = 0.1
    """X: gain of the bonus (>= 0)."""


@dataclass
class AlgorithmConfig:
    name: str = "q"
    """Preset name, as typed on the command line (conf/algorithm/<name>.yaml)."""
    alpha: float = 0.3
    """Learning rate of the baseline update (paper 7.1)."""
    gamma: float = 0.95
    """Discount rate (paper 7.1); replaced per state by switch R."""
    rewards: RewardsConfig = field(default_factory=RewardsConfig)
    epsilon: EpsilonConfig = field(default_factory=EpsilonConfig)
    learning_rate: LearningRateConfig = field(default_factory=LearningRateConfig)
    backtrack: BacktrackConfig = field(default_factory=BacktrackConfig)
    chains: ChainsConfig = field(default_factory=ChainsConfig)
    subtargets: SubtargetsConfig = field(default_factory=SubtargetsConfig)
    apf: ApfConfig = field(default_factory=ApfConfig)
    distance_reward: DistanceRewardConfig = field(default_factory=DistanceRewardConfig)
    dyna2: Dyna2Config = field(default_factory=Dyna2Config)
    model: ModelConfig = field(default_factory=ModelConfig)
    traces: TracesConfig = field(default_factory=TracesConfig)
    count_bonus: CountBonusConfig = field(default_factory=CountBonusConfig)


@dataclass
class RandomMapConfig:
    size: int = 16
    """Side of the square map."""
    density: float = 0.2
    """Fraction of blocked cells."""
    seed: int = 0
    """Seed of the obstacle draw (independent of the run seed)."""


@dataclass
class PerturbConfig:
    seed: int = 0
    """Seed of the cell draw (qpp.mapgen.perturb; independent of the run seed)."""
    cells: int = 2
    """Cells flipped (blocked <-> free; never start or goal), redrawn until the optimal path changes."""


@dataclass
class MapsConfig:
    dir: Optional[str] = None
    """A folder of Moving AI .map files (each with its .map.scen): the sweeper runs the sweep's maps over them."""


@dataclass
class MapConfig:
    name: Optional[str] = None
    """Map name (defaults to the file stem)."""
    layout: Optional[str] = None
    """ASCII layout: '.' free, '#' blocked, 'S' start, 'G' goal."""
    file: Optional[str] = None
    """Moving AI .map file; a bare name is looked up among the packaged maps."""
    start: Optional[list[int]] = None
    """[row, col] of the start for a .map file."""
    goal: Optional[list[int]] = None
    """[row, col] of the goal for a .map file."""
    scen: Optional[str] = None
    """Moving AI .scen file giving start, goal and optimal length."""
    scen_index: Optional[int] = None
    """Scenario line of `scen`, counted from 0."""
    scen_sample: Optional[int] = None
    """Instead of scen_index: the k-th line of a fixed seeded sample of the scenario file (qpp.maps.scenario_sample)."""
    moves: int = 4
    """4 (up, right, down, left) or 8 (adds diagonals, no corner cutting)."""
    diagonal_cost: str = "1"
    """8 moves: '1' (Eq. 11's reward per move; scored against the fewest moves) or 'sqrt2' (move reward times the move's length; scored against the octile optimum). No effect with 4 moves."""
    random: Optional[RandomMapConfig] = None
    """A random square map for the scaling study (instead of layout or file)."""
    perturb: Optional[PerturbConfig] = None
    """Flip cells of the map, seeded (map=env1_perturbed: a family of env2 for Table 4); null: none."""
    kind: Optional[str] = None
    """A generated map (map=generated): maze, rooms or random (instead of layout, file or random)."""
    size: Optional[int] = None
    """Side of a generated map (>= 4; a maze or rooms map needs 2 corridors or rooms per side)."""
    seed: Optional[int] = None
    """Seed of a generated map (independent of the run seed)."""
    pair: Optional[int] = None
    """Start-goal pair of a generated map, 0..4, drawn from Moving AI-like length buckets (qpp.mapgen.PAIR_RULE)."""
    corridor: Optional[int] = None
    """Corridor width of a generated maze: 1 or 2."""
    room: Optional[int] = None
    """Side (free cells) of a generated rooms map's rooms, >= 1 (3 as in room-32-32-4)."""
    density: Optional[float] = None
    """Blocked fraction of a generated random map (exact to one cell), in [0, 0.5]."""


@dataclass
class TrainConfig:
    max_episodes: int = 2000
    """Episodes before a run that has not converged stops (censored)."""
    max_steps: Optional[int] = None
    """Steps before an episode is truncated; null means 10 x free cells."""
    max_total_steps: Optional[int] = None
    """Budget of environment steps for the whole run (the episode that crosses it is the last); null: none.
    A run stopped by the budget before converging is censored, like one that reaches max_episodes."""


@dataclass
class ConvergenceConfig:
    criterion: str = "length"
    """Headline criterion (SPEC 2): 'length' (K goal-reaching greedy paths of equal length), 'identical' (the same path) or 'optimal' (oracle: the optimal length); all three are always reported."""
    patience: int = 10
    """K: goal-reaching greedy paths in a row that mean convergence, for every criterion (SPEC 2)."""
    stop: bool = True
    """Stop once 'length' and 'identical' have both converged (false trains all max_episodes, still reporting every e*)."""


MAX_EPISODES = 1_000_000
"""Upper bound of train.max_episodes: the run keeps ~15 float64 records per episode (~120 MB at the bound)."""

MAX_STEPS = 10_000_000
"""Upper bound of train.max_steps: an episode's trajectory buffers take 24 bytes a step (~240 MB at the bound)."""

MAX_TOTAL_STEPS = 2**62
"""Upper bound of train.max_total_steps: the kernels count steps in int64, with room for one more episode."""


def check_finite(node: Any, prefix: str = "") -> None:
    """Raise ConfigError naming the first float of `node` (a config, mapping or list, walked in full) that is NaN
    or infinite: no formula of qpp takes one, and a NaN reward or gain gives a NaN Q table counted as data."""
    if isinstance(node, DictConfig):
        node = OmegaConf.to_container(node, resolve=True, throw_on_missing=False)
    if isinstance(node, Mapping):
        for k, v in node.items():
            check_finite(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(node, Sequence) and not isinstance(node, (str, bytes)):
        for i, v in enumerate(node):
            check_finite(v, f"{prefix}[{i}]")
    elif isinstance(node, float) and not math.isfinite(node):
        raise ConfigError(f"config key {prefix}={node!r}: must be a finite number")


def check_ranges(algo: Any, train: Any = None, convergence: Any = None, map: Any = None,  # noqa: A002
                 tracking: Any = None) -> None:
    """Raise ConfigError naming the first key whose value is out of range (`map`: its diagonal cost and the
    generated-map and perturbation keys; the map loader checks the rest of a map; `tracking`: its choices)."""

    def bad(key: str, value: Any, rule: str) -> None:
        raise ConfigError(f"config key {key}={value!r}: must be {rule}")

    a = algo
    if not 0.0 < a.alpha <= 1.0:
        bad("algorithm.alpha", a.alpha, "in (0, 1]")
    if not 0.0 <= a.gamma <= 1.0:
        bad("algorithm.gamma", a.gamma, "in [0, 1]")
    if not 0.0 < a.learning_rate.lambda_a <= 1.0:
        bad("algorithm.learning_rate.lambda_a", a.learning_rate.lambda_a, "in (0, 1]")
    choices = {
        "algorithm.epsilon.schedule": (a.epsilon.schedule, ("inverse", "constant", "pathnum")),
        "algorithm.learning_rate.schedule": (a.learning_rate.schedule, ("constant", "paper")),
        "algorithm.backtrack.when": (a.backtrack.when, ("step", "episode")),
        "algorithm.apf.per": (a.apf.per, ("state", "successor")),
        "algorithm.apf.metric": (a.apf.metric, ("euclidean", "geodesic")),
        "algorithm.distance_reward.metric": (a.distance_reward.metric, ("euclidean", "geodesic")),
        "algorithm.distance_reward.form": (a.distance_reward.form, ("paper", "shaping")),
        "algorithm.model.kind": (a.model.kind, ("none", "dynaq", "prioritized")),
        "algorithm.epsilon.mid": (a.epsilon.mid, ("hold", "inverse")),
        "algorithm.epsilon.count": (a.epsilon.count, ("chains", "episodes")),
    }
    if not isinstance(a.distance_reward.gamma_clip, bool):
        bad("algorithm.distance_reward.gamma_clip", a.distance_reward.gamma_clip, "true or false")
    for key, (value, allowed) in choices.items():
        if value not in allowed:
            bad(key, value, "one of " + ", ".join(allowed))
    if not 0.0 <= a.epsilon.initial <= 1.0:
        bad("algorithm.epsilon.initial", a.epsilon.initial, "in [0, 1]")
    if a.epsilon.n_min < 0 or a.epsilon.n_max < a.epsilon.n_min:
        bad("algorithm.epsilon.n_max", a.epsilon.n_max, f">= n_min ({a.epsilon.n_min}) >= 0")
    if a.epsilon.f_e <= 0:
        bad("algorithm.epsilon.f_e", a.epsilon.f_e, "> 0")
    if not 0.0 <= a.subtargets.value_th <= 1.0:
        bad("algorithm.subtargets.value_th", a.subtargets.value_th, "in [0, 1]")
    if a.subtargets.start_episode < 1:
        bad("algorithm.subtargets.start_episode", a.subtargets.start_episode, ">= 1")
    if a.apf.d_0 <= 0:
        bad("algorithm.apf.d_0", a.apf.d_0, "> 0")
    if a.distance_reward.k_phi < 0:
        bad("algorithm.distance_reward.k_phi", a.distance_reward.k_phi, ">= 0")
    for key, value in (("algorithm.dyna2.rollouts", a.dyna2.rollouts), ("algorithm.dyna2.depth", a.dyna2.depth),
                       ("algorithm.model.n", a.model.n)):
        if value < 0:
            bad(key, value, ">= 0")
    if a.model.theta < 0:
        bad("algorithm.model.theta", a.model.theta, ">= 0")
    if a.count_bonus.beta < 0:
        bad("algorithm.count_bonus.beta", a.count_bonus.beta, ">= 0")
    if not 0.0 <= a.traces.lam <= 1.0:
        bad("algorithm.traces.lam", a.traces.lam, "in [0, 1]")
    if a.traces.enabled and (a.model.kind != "none" or a.dyna2.enabled or a.backtrack.enabled):
        bad("algorithm.traces.enabled", True, "used alone (not with model, dyna2 or backtrack)")
    if train is not None:
        if not 1 <= train.max_episodes <= MAX_EPISODES:
            bad("train.max_episodes", train.max_episodes, f"in [1, {MAX_EPISODES:_}] (memory of the records)")
        if train.max_steps is not None and not 1 <= train.max_steps <= MAX_STEPS:
            bad("train.max_steps", train.max_steps, f"in [1, {MAX_STEPS:_}] (memory of a trajectory) or null")
        budget = getattr(train, "max_total_steps", None)
        if budget is not None and not 1 <= budget <= MAX_TOTAL_STEPS:
            bad("train.max_total_steps", budget, "in [1, 2**62] (an int64 step counter) or null")
    if map is not None:
        cost = getattr(map, "diagonal_cost", "1")
        if cost not in ("1", "sqrt2"):
            bad("map.diagonal_cost", cost, "one of 1, sqrt2")
        _check_map_ranges(map, bad)
    if convergence is not None:
        if convergence.patience < 1:
            bad("convergence.patience", convergence.patience, ">= 1")
        criterion = getattr(convergence, "criterion", "length")
        if criterion not in ("length", "identical", "optimal"):
            bad("convergence.criterion", criterion, "one of length, identical, optimal")
    if tracking is not None:
        for key, allowed in (("figures", FIGURES), ("series", SERIES_CHOICES)):
            value = getattr(tracking, key, None) if not hasattr(tracking, "get") else tracking.get(key)
            if value not in allowed:
                bad(f"tracking.{key}", value, "one of " + ", ".join(allowed))


def _check_map_ranges(m: Any, bad: Any) -> None:
    """The ranges of MapConfig's generator and perturbation keys (None: not used)."""
    get = m.get if hasattr(m, "get") else (lambda k, d=None: getattr(m, k, d))
    kind = get("kind")
    if kind is not None and kind not in ("maze", "rooms", "random"):
        bad("map.kind", kind, "one of maze, rooms, random")
    lows = {"map.size": (get("size"), 4), "map.seed": (get("seed"), 0), "map.room": (get("room"), 1)}
    perturb = get("perturb")
    if perturb is not None:
        lows.update({"map.perturb.seed": (perturb.seed, 0), "map.perturb.cells": (perturb.cells, 1)})
    for key, (value, low) in lows.items():
        if value is not None and value < low:
            bad(key, value, f">= {low}")
    if get("pair") is not None and not 0 <= get("pair") <= 4:
        bad("map.pair", get("pair"), "in 0..4")
    if get("corridor") is not None and get("corridor") not in (1, 2):
        bad("map.corridor", get("corridor"), "1 or 2")
    if get("density") is not None and not 0.0 <= get("density") <= 0.5:
        bad("map.density", get("density"), "in [0, 0.5]")


def algorithm_config(overrides: dict | DictConfig | None = None) -> DictConfig:
    """A typed algorithm config: the defaults merged with `overrides` (for library users and tests)."""
    base = OmegaConf.structured(AlgorithmConfig)
    return OmegaConf.merge(base, overrides) if overrides else base


@dataclass
class TrackingConfig:
    uri: Optional[str] = None
    """MLflow tracking URI; null means the embedded SQLite store at the project root (absolute sqlite:/// URI)."""
    experiment: Optional[str] = None
    """MLflow experiment name; null means the experiment config's name (or 'default' for a single run)."""
    artifacts: Optional[str] = None
    """Artifact root for a new experiment on the embedded store; null means <project root>/mlartifacts."""
    figures: str = "none"
    """Per-run figure artifacts: none (default; the report draws what it shows from q_table.npy) | all (path.png)."""
    series: str = "charted"
    """MLflow metric series: charted (train/steps, train/greedy_path_length; default) | all (every record)."""


FIGURES = ("none", "all")
"""Choices of tracking.figures."""

SERIES_CHOICES = ("charted", "all")
"""Choices of tracking.series (every record is in the episodes.csv.gz artifact either way)."""


@dataclass
class Config:
    """The primary config composed by `conf/config.yaml`."""

    seed: int = 0
    """Seed of the run's own np.random.Generator."""
    algorithm: AlgorithmConfig = field(default_factory=AlgorithmConfig)
    map: MapConfig = field(default_factory=MapConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    convergence: ConvergenceConfig = field(default_factory=ConvergenceConfig)
    maps: MapsConfig = field(default_factory=MapsConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    experiment: Any = None
    """The experiment config (a sweep declaration); see conf/experiment/."""
    rerun: bool = False
    """Run even when a FINISHED run with the same run key exists in the experiment."""


def unique_suffix() -> str:
    """``p<pid>-<4 hex>``: this process's id and a random part, for folder names that two processes starting in
    the same microsecond must not share (``${qpp.unique:}`` in hydra.run.dir and hydra.sweep.dir)."""
    import os
    import secrets

    return f"p{os.getpid()}-{secrets.token_hex(2)}"


def register_configs() -> None:
    """Register the schemas in Hydra's ConfigStore and the ``qpp.unique`` resolver (call before composing).

    The resolver is cached (like Hydra's ``now``): every job of a sweep, and every read of a folder name,
    sees the value of the launching process."""
    from hydra.core.config_store import ConfigStore

    if not OmegaConf.has_resolver("qpp.unique"):
        OmegaConf.register_new_resolver("qpp.unique", unique_suffix, use_cache=True)

    cs = ConfigStore.instance()
    cs.store(name="base_config", node=Config)
    cs.store(group="algorithm", name="algorithm_schema", node=AlgorithmConfig)
    cs.store(group="map", name="map_schema", node=MapConfig)


def schema_keys() -> tuple[frozenset[str], frozenset[str]]:
    """(every dotted key of the `Config` schema, nodes and leaves; the keys of nodes typed Any, under which any
    key is allowed): what `check_keys` accepts."""
    import dataclasses
    import typing

    keys: set[str] = set()
    free: set[str] = {"hydra"}

    def walk(cls: Any, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            key = f"{prefix}{f.name}"
            keys.add(key)
            kind = hints.get(f.name, Any)
            args = [a for a in typing.get_args(kind) if a is not type(None)]
            inner = args[0] if typing.get_origin(kind) is typing.Union and len(args) == 1 else kind
            if dataclasses.is_dataclass(inner):
                walk(inner, key + ".")
            elif inner is Any:
                free.add(key)

    walk(Config, "")
    return frozenset(keys), frozenset(free)


def unknown_key_message(key: str) -> str | None:
    """None when `key` (dotted, as typed without +/~) is a schema key or lies under a free node (``experiment``,
    ``hydra``); else "config key K: not a config key" with the closest schema key as a suggestion (difflib)."""
    import difflib

    keys, free = schema_keys()
    if key in keys or key in free or any(key.startswith(f + ".") for f in free):
        return None
    text = f"config key {key}: not a config key"
    close = difflib.get_close_matches(key, sorted(keys), n=1, cutoff=0.6)
    if not close:  # a typo in the node name only: match the node, keep the rest
        head, _, rest = key.partition(".")
        node = difflib.get_close_matches(head, sorted(k for k in keys if "." not in k), n=1, cutoff=0.6)
        if node and rest and f"{node[0]}.{rest}" in keys:
            close = [f"{node[0]}.{rest}"]
    return text + (f"; did you mean `{close[0]}`?" if close else " (see qpp/config.py for the keys)")


def check_keys(cfg: Any) -> None:
    """ConfigError naming the first key of `cfg` (a composed config) that the schema does not have (added with
    ``+key=...``, or by a YAML file), with the closest schema key as a suggestion."""
    keys, free = schema_keys()

    def walk(node: Any, prefix: str) -> None:
        if prefix in free or (isinstance(node, DictConfig) and node._is_none()):
            return
        items = node.items_ex(resolve=False) if isinstance(node, DictConfig) else node.items()
        for k, v in items:
            key = f"{prefix}.{k}" if prefix else str(k)
            leaf = v
            while key not in keys and isinstance(leaf, (DictConfig, dict)) and len(leaf):  # name the key as typed
                first = next(iter(leaf.keys()))
                key, leaf = f"{key}.{first}", leaf[first]
            message = unknown_key_message(key)
            if message is not None:
                raise ConfigError(message)
            if isinstance(v, (DictConfig, dict)):
                walk(v, key)

    walk(cfg, "")
