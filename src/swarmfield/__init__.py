"""swarmfield: swarm formation control with bivariate-normal potential fields.

Implements Barnes, Alvis, Fields, Valavanis and Moreno, *Swarm Formation Control with Potential
Fields Formed by Bivariate Normal Functions*: field terms in :mod:`swarmfield.fields`, vehicles
in :mod:`swarmfield.vehicles`, scenarios in :mod:`swarmfield.scenario`.

The names below are the whole top-level API (``dir(swarmfield)`` lists them); the classes are
imported on first use, so ``import swarmfield`` stays fast.
"""

from __future__ import annotations

import typing as _typing

__version__ = "0.1.0"

if _typing.TYPE_CHECKING:
    from pathlib import Path

    from swarmfield.result import Result
    from swarmfield.scenario.feasibility import FeasibilityWarning
    from swarmfield.scenario.schema import Scenario
    from swarmfield.simulation import Simulation

__all__ = [
    "FeasibilityWarning",
    "Result",
    "Scenario",
    "Simulation",
    "load_scenario",
    "simulate",
]


def load_scenario(
    source: _typing.Any = None, *, overrides: list[str] | tuple[str, ...] = ()
) -> Scenario:
    """Load and validate a scenario (preset name, file, dict or Scenario)."""
    from swarmfield.scenario.load import load_scenario as _load

    return _load(source, overrides=overrides)


def simulate(
    scenario: _typing.Any = None,
    out: str | Path | None = None,
    *,
    overrides: list[str] | tuple[str, ...] = (),
    plots: bool = True,
    force: bool = False,
) -> Result:
    """Run a scenario and return its :class:`Result`.

    Parameters
    ----------
    scenario : a preset name, a scenario file, a dict or a Scenario (default: paper-circle).
    out : the run directory. It must be new or empty unless ``force`` (which replaces a
        previous run there). Without it the run goes to a temporary directory that lives as
        long as the Result: it is deleted when the Result is garbage-collected or Python
        exits, so nothing is left behind; ``result.save(DIR)`` keeps a copy.
    overrides : ``KEY=VALUE`` strings, as ``swarmfield run --set``.
    plots : write formation.png, snapshots.png and metrics.png.
    force : write into a non-empty ``out``.
    """
    from swarmfield.run import run

    return run(scenario, out, overrides=overrides, plots=plots, force=force)


def __getattr__(name: str) -> _typing.Any:
    if name == "Simulation":
        from swarmfield.simulation import Simulation

        return Simulation
    if name == "Result":
        from swarmfield.result import Result

        return Result
    if name == "Scenario":
        from swarmfield.scenario.schema import Scenario

        return Scenario
    if name == "FeasibilityWarning":
        from swarmfield.scenario.feasibility import FeasibilityWarning

        return FeasibilityWarning
    raise AttributeError(f"module 'swarmfield' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The public API, the version, and the subpackages already imported."""
    loaded = [k for k, v in globals().items() if type(v) is type(_typing) and k[0] != "_"]
    return sorted({*__all__, "__version__", *loaded})
