"""The algorithm's config schema: one dataclass per switch of the paper (and per classical baseline), each field
with a one-line docstring. Paper parameters (Chen & Wang, section 7.1) are the defaults; docs/readings.md §3-4 say
how each is read. A preset (conf/algorithm/*.yaml) holds only values.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from omegaconf import DictConfig, OmegaConf

@dataclass
class RewardsConfig:
    move: float = -1.0
    """Reward of a normal move (paper Eq. 11); in [-1e6, 1e6]."""
    collide: float = -2.0
    """Reward of a move into an obstacle or off the grid; the agent stays (paper Eq. 11); in [-1e6, 1e6]."""
    goal: float = 10.0
    """Reward on reaching the goal, which terminates the episode (paper Eq. 11); in [-1e6, 1e6]."""


@dataclass
class EpsilonConfig:
    schedule: str = "inverse"
    """'inverse' (epsilon = initial / episode, the paper's baseline), 'constant', or 'pathnum' (switch E, Eq. 8)."""
    initial: float = 1.0
    """Epsilon of episode 1 (and the constant value for 'constant'); in [0, 1]."""
    step_renew: float = 0.05
    """E: step of the path-number update (Eq. 8); in [0, 1]."""
    n_min: int = 10
    """E: fewer start-goal chains than this raise epsilon (Eq. 8); in [0, 1_000_000]."""
    n_max: int = 50
    """E: at least this many start-goal chains lower epsilon (Eq. 8); in [0, 1_000_000]."""
    f_e: float = 50.0
    """E: exploration factor; larger means slower decrease (Eq. 8); in (0, 1e6]."""
    mid: str = "hold"
    """E between n_min and n_max: 'hold' epsilon (docs/readings.md §4 E) or 'inverse' (initial / episode, which Eq. 8 then adjusts; docs/readings.md §8)."""
    count: str = "chains"
    """E's n: 'chains' (distinct start-goal chains of the share-set) or 'episodes' (goal-reaching episodes that added one; docs/readings.md §8)."""


@dataclass
class LearningRateConfig:
    schedule: str = "constant"
    """'constant' (alpha) or 'paper' (switch L: lambda_a / episode^(1/5), Eq. 1)."""
    lambda_a: float = 0.35
    """L: the constant of Eq. 1; in (0, 1]."""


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
    """T: sub-targets are computed after this episode and every later one; in [1, 1_000_000]."""
    value_th: float = 0.9
    """T: a state in at least this fraction of library chains is a sub-target (Eq. 2); in [0, 1]."""
    basic_reward: float = 1.0
    """T: bonus basic_reward / d^(1/10) on first entering a sub-target in an episode (Eq. 3); in [-1e6, 1e6]."""
    potential: bool = False
    """PT: the sub-target potential field of paper 4.2 (Eq. 6-7), once per new sub-target."""


@dataclass
class ApfConfig:
    enabled: bool = False
    """P: potential-field initial Q table (paper 4.1, Eq. 4-5)."""
    per: str = "state"
    """'state' (every action of s gets the value of s, the paper) or 'successor' (the value of the cell it leads to)."""
    C_sc: float = 40.0
    """P, PT: the constant of Eq. 4 and Eq. 6-7; in [-1e6, 1e6]."""
    p_f: float = 1.0 / 30.0
    """P: attraction gain of Eq. 4 (subtracted: docs/readings.md §4 P); in [-1e6, 1e6]."""
    m: float = 2.0
    """P: exponent of the distance in Eq. 4; in [0, 16]."""
    p_r: float = 6.0
    """P: repulsion gain of Eq. 5 (subtracted: docs/readings.md §4 P); in [-1e6, 1e6]."""
    d_0: float = 3.0
    """P: range of the obstacle repulsion (Eq. 5); in (0, 1024]."""
    metric: str = "euclidean"
    """P, PT: d in Eq. 4 (attraction) and Eq. 6-7: 'euclidean' (the paper) or 'geodesic' (shortest path)."""


@dataclass
class DistanceRewardConfig:
    enabled: bool = False
    """R: distance-based reward and discount (paper 5.2, Eq. 9-10)."""
    k_d: float = 0.5
    """R: reward -k_d * d(s_new, goal) for a move that does not reach the goal (Eq. 9); in [-1e6, 1e6]."""
    C_gamma: float = 0.98
    """R: gamma(s_new) = C_gamma - k_gamma * d(s_new, goal), clipped to [0, 1] (Eq. 10); in [0, 1]."""
    k_gamma: float = 1.0 / 30.0
    """R: slope of Eq. 10; in [0, 1]."""
    gamma_clip: bool = True
    """R: clip Eq. 10's gamma to [0, 1] (docs/readings.md §4 R); false keeps it as printed, negative beyond C_gamma / k_gamma (docs/readings.md §8)."""
    metric: str = "euclidean"
    """R: d(s, goal) in Eq. 9-10 and in Phi: 'euclidean' (the paper) or 'geodesic' (shortest path)."""
    form: str = "paper"
    """R: 'paper' (Eq. 9-10) or 'shaping' (Eq. 11 + gamma Phi(s') - Phi(s), Phi = -k_phi d, fixed gamma)."""
    k_phi: float = 1.0
    """R, form=shaping: gain of the potential Phi(s) = -k_phi d(s, goal); in [0, 1e6]."""


@dataclass
class Dyna2Config:
    enabled: bool = False
    """D: the modified Dyna-2 with the known model (paper 6, Algorithm 6.1)."""
    rollouts: int = 2
    """D: simulated rollouts from the current state before each real action (our choice; paper silent);
    in [0, 100]."""
    depth: int = 10
    """D: maximum steps of one rollout (our choice; paper silent); in [0, 1000]."""


@dataclass
class ModelConfig:
    kind: str = "none"
    """Classical model-based planning: 'none', 'dynaq' (Sutton & Barto 8.2) or 'prioritized' (8.4)."""
    n: int = 5
    """Planning updates per real step; in [0, 1000]."""
    theta: float = 1e-4
    """Prioritized sweeping: priority threshold; in [0, 1e6]."""


@dataclass
class TracesConfig:
    enabled: bool = False
    """Watkins's Q(lambda) with replacing traces, cut on exploratory actions (Sutton & Barto 12.10)."""
    lam: float = 0.9
    """Trace decay lambda; in [0, 1]."""


@dataclass
class CountBonusConfig:
    enabled: bool = False
    """X: count-based exploration bonus beta / sqrt(n(s, a)) on each real step's reward (beyond the paper; MBIE-EB)."""
    beta: float = 0.1
    """X: gain of the bonus; in [0, 1e6]."""


@dataclass
class ExpectedSarsaConfig:
    enabled: bool = False
    """Y: expected SARSA's target in every Q update, the episode's epsilon-greedy policy's mean of Q(s', .) (beyond the paper)."""


@dataclass
class AlgorithmConfig:
    name: str = "q"
    """Preset name, as typed on the command line (conf/algorithm/<name>.yaml)."""
    alpha: float = 0.3
    """Learning rate of the baseline update (paper 7.1); in (0, 1]."""
    gamma: float = 0.95
    """Discount rate (paper 7.1); replaced per state by switch R; in [0, 1]."""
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
    expected_sarsa: ExpectedSarsaConfig = field(default_factory=ExpectedSarsaConfig)



def algorithm_config(overrides: dict | DictConfig | None = None) -> DictConfig:
    """A typed algorithm config: the defaults merged with `overrides` (for library users and tests)."""
    base = OmegaConf.structured(AlgorithmConfig)
    return OmegaConf.merge(base, overrides) if overrides else base
