"""Scenario files: the schema (:mod:`.schema`), dotted key paths into it for ``set`` events and
sweeps (:mod:`.keys`), one-line errors (:mod:`.errors`), validation
(:mod:`.validate`), the parameters over the events (:mod:`.timeline`), feasibility warnings
(:mod:`.feasibility`), loading TOML/YAML/presets/overrides (:mod:`.load`) and building the
engine (:mod:`.build`)."""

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
