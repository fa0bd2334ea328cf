"""Scenario files (docs/reference.md, Scenario file): typed, frozen, fully validated before
anything runs.

The package, by concern:

* :mod:`missionsim.sections`: the section dataclasses and their defaults;
* :mod:`missionsim.params`: the converters and rules of a key, and :class:`Param`;
* :mod:`missionsim.config.schema`: :data:`SCHEMA` (section -> key -> (converter, rule)),
  the plugin-chosen keys and the unknown-key suggestions;
* :mod:`missionsim.config.scenario`: :class:`Scenario` and its validation from parsed data;
* :mod:`missionsim.config.loading`: reading a TOML file.

Every problem is one :class:`~missionsim.errors.ConfigError` naming the file and the dotted key.
Imports run one way: ``missionsim.config`` imports :mod:`missionsim.plugins`, which never
imports it.
"""

from __future__ import annotations

from missionsim.config.loading import load_scenario, toml_value
from missionsim.config.scenario import (
    Scenario,
    apply_overrides,
    check_endpoints,
    scenario_from_mapping,
)
from missionsim.config.schema import (
    NAME_MAX,
    PLUGIN_KEYS,
    RANDOM_MAP_KEYS,
    SCHEMA,
    converter_kind,
    dir_name_problem,
    key_label,
    random_only_keys,
    rule_text,
)
from missionsim.params import Param, param_values
from missionsim.sections import (
    CostConfig,
    EstimatorConfig,
    FaultConfig,
    HealthConfig,
    LimitsConfig,
    MapConfig,
    PlannerConfig,
    PrognosisConfig,
    VehicleConfig,
)

__all__ = [
    "NAME_MAX", "PLUGIN_KEYS", "RANDOM_MAP_KEYS", "SCHEMA", "CostConfig", "EstimatorConfig",
    "FaultConfig", "HealthConfig", "LimitsConfig", "MapConfig", "Param", "PlannerConfig",
    "PrognosisConfig", "Scenario", "VehicleConfig", "apply_overrides", "check_endpoints",
    "converter_kind", "dir_name_problem", "key_label", "load_scenario", "param_values", "random_only_keys",
    "rule_text", "scenario_from_mapping", "toml_value",
]
