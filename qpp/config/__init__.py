"""Config schemas and checks: one dataclass per config node, each field with a one-line docstring.

The YAML files under ``conf/`` hold only values; these dataclasses give them types (Hydra rejects a switch
given a value of the wrong type) and their defaults (the one place of every default), and the checks add
ranges, finiteness and unknown keys, so that a bad config is refused with a one-line error naming the key
before any run starts.

* `algorithm.py`: the algorithm's schema, one dataclass per switch (`AlgorithmConfig`, `algorithm_config`);
* `schema.py`: the map, training, convergence and tracking nodes and the primary `Config`;
* `report.py`: the report stage's schema (`ReportAppConfig`, its comparisons `ComparisonConfig`);
* `checks.py`: `ConfigError`, `check_finite`, `check_ranges`, `check_keys`, `unknown_key_message`;
* `register.py`: `register_configs`, explicit (importing qpp.config registers nothing).
"""

from qpp.config.algorithm import (AlgorithmConfig, ApfConfig, BacktrackConfig, ChainsConfig, CountBonusConfig,
                                  DistanceRewardConfig, Dyna2Config, EpsilonConfig, LearningRateConfig, ModelConfig,
                                  RewardsConfig, SubtargetsConfig, TracesConfig, algorithm_config)
from qpp.config.checks import (MAX_EPISODES, MAX_STEPS, MAX_TOTAL_STEPS, ConfigError, check_finite, check_keys,
                               check_ranges, schema_keys, unknown_key_message)
from qpp.config.report import ComparisonConfig, ControlConfig, ReportAppConfig, ReportConfig, RunsFilter
from qpp.config.register import register_configs, unique_suffix
from qpp.config.schema import (FIGURES, SERIES_CHOICES, Config, ConvergenceConfig, MapConfig, MapsConfig,
                               PerturbConfig, RandomMapConfig, TrackingConfig, TrainConfig)

__all__ = [
    "FIGURES", "MAX_EPISODES", "MAX_STEPS", "MAX_TOTAL_STEPS", "SERIES_CHOICES", "AlgorithmConfig", "ApfConfig",
    "BacktrackConfig", "ChainsConfig", "ComparisonConfig", "Config", "ControlConfig", "CountBonusConfig", "ConfigError", "ConvergenceConfig", "DistanceRewardConfig",
    "Dyna2Config", "EpsilonConfig", "LearningRateConfig", "MapConfig", "MapsConfig", "ModelConfig", "PerturbConfig",
    "RandomMapConfig", "ReportAppConfig", "ReportConfig", "RewardsConfig", "RunsFilter", "SubtargetsConfig", "TracesConfig", "TrackingConfig", "TrainConfig",
    "algorithm_config", "check_finite", "check_keys", "check_ranges", "register_configs", "schema_keys",
    "unique_suffix", "unknown_key_message",
]
