"""Every switch of qpp, one record each (`SWITCHES`): the facts about a switch that the rest of the code reads.

A switch is its config node under ``algorithm`` (`Switch.node`), the key of that node that turns it on and the
value that means "on" (`Switch.gate`, `Switch.on`; some need another switch on too, `Switch.requires`), a one-line
description, the paper's section and our reading's (docs/readings.md), what it tells the method beyond rewards
and its own transitions (`Switch.information`, docs/readings.md §9), the ranges of its keys, its place in the
ablations, the keys the report lists the values of, and whether the golden records know its keys. The run's
description (`switches_on`), its information class (`information_class`), the report's deviations section and
ablation members, the kernels' warm-up, the golden test and the range checks all read these records: adding a
switch adds its record here, and edits no list elsewhere.

The functions that read these records (`switches_on`, `information_class`, `warmup_overrides`, ...) are in
`qpp.switch_facts`, and importable from here too.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from qpp.limits import MAX_EPISODES, MAX_SIDE, REWARD, number_text

__all__ = ["CLASSES", "GEOMETRY", "Ladder", "NONE", "ORACLE", "Range", "SWITCHES", "Switch", "added_params", "by_letter",
           "information_class", "is_on", "ladder", "leave_one_out", "run_keys", "switches_on", "warmup_overrides"]

NONE, GEOMETRY, ORACLE = "none", "geometry", "oracle"
CLASSES = (NONE, GEOMETRY, ORACLE)
"""Information classes, least told first (docs/readings.md §9): `NONE`, anything learned from experience;
`GEOMETRY`, the map's coordinates and walls used by a formula; `ORACLE`, anything a planner computed."""


@dataclass(frozen=True)
class Range:
    """The values a key of the switch's node may take: a closed or open interval, or a set of choices."""

    key: str
    """The key under the switch's node (``rollouts``)."""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    """The interval excludes `low` (``> low``)."""
    high_open: bool = False
    choices: tuple[Any, ...] = ()
    """The allowed values (instead of an interval)."""

    def holds(self, value: Any) -> bool:
        """Whether `value` is allowed."""
        if self.choices:
            return value in self.choices and type(value) is type(self.choices[0])
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or (value < self.high if self.high_open else value <= self.high)

    @property
    def rule(self) -> str:
        """The rule as a check's message says it (``in (0, 1]``, ``>= 0``, ``one of step, episode``)."""
        if self.choices:
            if all(isinstance(c, bool) for c in self.choices):
                return "true or false"
            return "one of " + ", ".join(str(c) for c in self.choices)
        low, high = number_text(self.low), number_text(self.high)
        if self.low is not None and self.high is not None:
            return f"in {'(' if self.low_open else '['}{low}, {high}{')' if self.high_open else ']'}"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {low}"
        return f"{'<' if self.high_open else '<='} {high}"


@dataclass(frozen=True)
class Ladder:
    """A switch's rung of the ablation ladder (conf/ablation/<preset>.yaml on ``algorithm=q``)."""

    position: int
    """The rung's number: it adds this switch to the last rung before it that is not a side branch."""
    preset: str
    """The rung's config (its runs' tag qpp.preset)."""
    switches: str
    """What the rung runs, as the report says it."""
    side: bool = False
    """A side branch: no later rung builds on it."""


@dataclass(frozen=True)
class Switch:
    """One switch: its config, what it is, what it is told, and where the study uses it."""

    letter: str
    """Its name in run descriptions, ablations and the docs (``L``, ``PT``, ``model=dynaq``)."""
    node: str
    """Its config node under ``algorithm`` (``learning_rate``)."""
    gate: str
    """The key of the node that turns it on (``schedule``)."""
    on: Any
    """The gate's value that means on (``paper``; ``True`` for an ``enabled`` key)."""
    description: str
    """What it does, in one line."""
    paper: str
    """The paper's section (``2.2, Eq. 1``); empty for a switch beyond the paper."""
    reading: str
    """How qpp reads it: the section of docs/readings.md (``§4 L``)."""
    information: str = NONE
    """Its information class when on (`CLASSES`)."""
    information_if: tuple[tuple[str, Any, str], ...] = ()
    """(key under ``algorithm``, value, class): a higher class when that key has that value (a geodesic metric)."""
    requires: tuple[str, ...] = ()
    """Letters of the switches it needs on too (S updates over C's chains)."""
    excludes: tuple[str, ...] = ()
    """Letters of the switches it may not run with (the check refuses the pair)."""
    ranges: tuple[Range, ...] = ()
    """The ranges of its node's keys (checked before any run)."""
    ladder: Ladder | None = None
    """Its rung of the ablation ladder, if any."""
    loo: str | None = None
    """Leave-one-out: what the member without it runs (``constant alpha``); None: not in leave-one-out."""
    run_keys: tuple[tuple[str, str], ...] = ()
    """(key under the node, label): keys whose values in its runs the report lists."""
    warmup: Mapping[str, Any] = field(default_factory=dict)
    """More values of its node for the kernels' warm-up on a 3 x 3 map (so that it acts within 3 episodes)."""
    recorded: bool = True
    """The golden records (tests/data/golden.json) hold its node's keys; False: added since, compared at their
    defaults (`added_params`)."""

    @property
    def gate_key(self) -> str:
        """The gate's dotted key (``algorithm.learning_rate.schedule``)."""
        return f"algorithm.{self.node}.{self.gate}"


SWITCHES: tuple[Switch, ...] = (
    Switch("L", "learning_rate", "schedule", "paper", "the learning rate lambda_a / episode^(1/5) in every update",
           "2.2, Eq. 1", "§4 L", ranges=(Range("lambda_a", 0.0, 1.0, low_open=True),),
           ladder=Ladder(1, "ladder_01_L", "q + L"), loo="constant alpha"),
    Switch("B", "backtrack", "enabled", True,
           "single-chain backtracking: the episode's memory swept back after every step (or once at its end)", "2.1",
           "§4 B", ranges=(Range("when", choices=("step", "episode")),),
           ladder=Ladder(2, "ladder_02_LB", "q + L + B (side branch: scbq)", side=True),
           run_keys=(("when", "backtrack.when (runs with B)"),)),
    Switch("C", "chains", "enabled", True, "the SQ update over the episode's single-chain set", "3.1-3.2", "§4 C",
           ladder=Ladder(3, "ladder_03_LC", "q + L + C"), loo="no chain update"),
    Switch("S", "chains", "share", True, "the SQ update over the shared chain library of all episodes", "3.3",
           "§4 S", requires=("C",), ladder=Ladder(4, "ladder_04_LCS", "q + L + C + S"), loo="episode's chains only"),
    Switch("T", "subtargets", "enabled", True,
           "sub-targets from the shared library, with a distance bonus on first entry", "3.4, Eq. 2-3", "§4 T",
           information=GEOMETRY, ranges=(Range("value_th", 0.0, 1.0), Range("start_episode", 1, MAX_EPISODES),
                   Range("basic_reward", -REWARD, REWARD)),
           ladder=Ladder(5, "ladder_05_T", "+ T"), loo="no sub-targets",
           run_keys=(("start_episode", "sub-targets from episode (runs with T)"),), warmup={"start_episode": 1}),
    Switch("P", "apf", "enabled", True, "the potential-field initial Q table", "4.1, Eq. 4-5", "§4 P",
           information=GEOMETRY, information_if=(("apf.metric", "geodesic", ORACLE),),
           ranges=(Range("per", choices=("state", "successor")), Range("metric", choices=("euclidean", "geodesic")),
                   Range("d_0", 0.0, float(MAX_SIDE), low_open=True), Range("C_sc", -REWARD, REWARD),
                   Range("p_f", -REWARD, REWARD), Range("m", 0.0, 16.0), Range("p_r", -REWARD, REWARD)),
           ladder=Ladder(6, "ladder_06_P", "+ P"), loo="Q starts at 0", run_keys=(("per", "apf.per (runs with P)"),)),
    Switch("PT", "subtargets", "potential", True, "the potential field of each new sub-target", "4.2, Eq. 6-7",
           "§4 PT", information=GEOMETRY, information_if=(("apf.metric", "geodesic", ORACLE),), requires=("T",),
           ladder=Ladder(7, "ladder_07_PT", "+ PT"), loo="no sub-target field"),
    Switch("E", "epsilon", "schedule", "pathnum", "the path-number exploration rate", "5.1, Eq. 8", "§4 E",
           ranges=(Range("mid", choices=("hold", "inverse")), Range("count", choices=("chains", "episodes")),
                   Range("f_e", 0.0, REWARD, low_open=True), Range("step_renew", 0.0, 1.0),
                   Range("n_min", 0, MAX_EPISODES), Range("n_max", 0, MAX_EPISODES)),
           ladder=Ladder(8, "ladder_08_E", "+ E"), loo="epsilon = 1/episode"),
    Switch("R", "distance_reward", "enabled", True,
           "the distance reward and discount (or potential-based shaping of the paper's rewards)", "5.2, Eq. 9-10",
           "§4 R", information=GEOMETRY, information_if=(("distance_reward.metric", "geodesic", ORACLE),),
           ranges=(Range("gamma_clip", choices=(True, False)), Range("metric", choices=("euclidean", "geodesic")),
                   Range("form", choices=("paper", "shaping")), Range("k_phi", 0.0, REWARD),
                   Range("k_d", -REWARD, REWARD), Range("C_gamma", 0.0, 1.0), Range("k_gamma", 0.0, 1.0)),
           ladder=Ladder(9, "ladder_09_R", "+ R (= sspfq)"), loo="paper rewards, constant gamma"),
    Switch("D", "dyna2", "enabled", True, "the modified Dyna-2: rollouts in the known model before each real action",
           "6, Algorithm 6.1", "§4 D", information=GEOMETRY, ranges=(Range("rollouts", 0, 100), Range("depth", 0, 1000)),
           ladder=Ladder(10, "ladder_10_D", "+ D (= dyna_sspfq)"), loo="= sspfq",
           run_keys=(("rollouts", "Dyna-2 rollouts (runs with D)"), ("depth", "Dyna-2 depth (runs with D)"))),
    Switch("X", "count_bonus", "enabled", True,
           "a count-based exploration bonus beta / sqrt(n(s, a)) on each real step's reward (MBIE-EB)", "", "§8",
           ranges=(Range("beta", 0.0, REWARD),), recorded=False),
    Switch("Y", "expected_sarsa", "enabled", True,
           "expected SARSA's target, r + gamma sum_a pi(a|s') Q(s', a) under the episode's epsilon-greedy policy, in "
           "every Q update (Sutton & Barto 6.6)", "", "§8", excludes=("traces",), recorded=False),
    Switch("model=dynaq", "model", "kind", "dynaq",
           "Dyna-Q: a learned model and n planning updates a real step (Sutton & Barto 8.2)", "", "§8",
           ranges=(Range("kind", choices=("none", "dynaq", "prioritized")), Range("n", 0, 1000))),
    Switch("model=prioritized", "model", "kind", "prioritized",
           "prioritized sweeping: a learned model and a queue of updates by priority (Sutton & Barto 8.4)", "", "§8",
           ranges=(Range("theta", 0.0, REWARD),)),
    Switch("traces", "traces", "enabled", True,
           "Watkins's Q(lambda) with replacing traces, cut on exploratory actions (Sutton & Barto 12.10)", "", "§8",
           excludes=("B", "D", "model=dynaq", "model=prioritized"), ranges=(Range("lam", 0.0, 1.0),)),
)
"""Every switch: the paper's in the paper's order (L .. D), then the ones beyond it and the classical baselines'."""


def by_letter(letter: str) -> Switch:
    """The switch named `letter` (KeyError: no such switch)."""
    return _LETTERS[letter]


_LETTERS = {s.letter: s for s in SWITCHES}


def _text(value: Any) -> str:
    """A value as compared: as MLflow stores it in a param (``true``, ``paper``, ``0.1``), in lower case (a runs table
    read back may hold ``True``)."""
    return str(value).lower()


_FACTS = frozenset(("added_params", "information_class", "is_on", "ladder", "leave_one_out", "run_keys", "switches_on",
                    "warmup_overrides"))
"""What `qpp.switch_facts` reads off `SWITCHES`, also importable from here."""


def __getattr__(name: str) -> Any:
    """`qpp.switch_facts`' functions (`_FACTS`) as this module's (imported when first asked for)."""
    if name in _FACTS:
        from qpp import switch_facts

        return getattr(switch_facts, name)
    raise AttributeError(f"module 'qpp.switches' has no attribute {name!r}")
