"""Scenario files: the schema, loading (TOML/YAML/presets/overrides) and building the engine."""

from swarmfield.scenario.load import (
    ScenarioError,
    apply_overrides,
    load_scenario,
    preset_names,
    preset_path,
    read_file,
    validate,
)
from swarmfield.scenario.schema import Scenario

__all__ = [
    "Scenario",
    "ScenarioError",
    "apply_overrides",
    "load_scenario",
    "preset_names",
    "preset_path",
    "read_file",
    "validate",
]
