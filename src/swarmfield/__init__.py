"""swarmfield: swarm formation control with bivariate-normal potential fields.

Implements Barnes, Alvis, Fields, Valavanis and Moreno, *Swarm Formation Control with Potential
Fields Formed by Bivariate Normal Functions*: field terms in :mod:`swarmfield.fields`, vehicles
in :mod:`swarmfield.vehicles`, scenarios in :mod:`swarmfield.scenario`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from swarmfield.result import Result
    from swarmfield.scenario.schema import Scenario
    from swarmfield.simulation import Simulation

__all__ = ["Result", "Scenario", "Simulation", "load_scenario", "simulate"]


def load_scenario(source: Any = None, *, overrides: list[str] | tuple[str, ...] = ()) -> Scenario:
    """Load and validate a scenario (preset name, file, dict or Scenario)."""
    from swarmfield.scenario.load import load_scenario as _load

    return _load(source, overrides=overrides)


def simulate(
    scenario: Any = None,
    out: str | Path | None = None,
    *,
    overrides: list[str] | tuple[str, ...] = (),
    plots: bool = True,
    force: bool = False,
) -> Result:
    """Run a scenario to ``out`` (a temporary directory when None) and return its Result."""
    from swarmfield.run import run

    return run(scenario, out, overrides=overrides, plots=plots, force=force)


def __getattr__(name: str) -> Any:
    if name == "Simulation":
        from swarmfield.simulation import Simulation

        return Simulation
    if name == "Result":
        from swarmfield.result import Result

        return Result
    if name == "Scenario":
        from swarmfield.scenario.schema import Scenario

        return Scenario
    raise AttributeError(f"module 'swarmfield' has no attribute {name!r}")
