"""Vehicle models: the field's velocity command in, motion out.

One module per model; :data:`VEHICLES` maps the scenario name (``swarm.vehicle``) to its class
and :func:`make_vehicle` builds one from validated keyword parameters.
"""

from __future__ import annotations

import difflib
from dataclasses import fields
from typing import Any

from .base import COMMON_COLUMNS, FULL_COLUMNS, FloatArray, Vehicle, union_columns, wrap_angle
from .point import PointVehicle
from .rc_truck import RCTruck
from .uav import UAVehicle
from .unicycle import UnicycleVehicle

__all__ = [
    "COMMON_COLUMNS",
    "FULL_COLUMNS",
    "GROUND_VEHICLES",
    "VEHICLES",
    "FloatArray",
    "PointVehicle",
    "RCTruck",
    "UAVehicle",
    "UnicycleVehicle",
    "Vehicle",
    "make_vehicle",
    "union_columns",
    "vehicle_parameters",
    "wrap_angle",
]

#: Scenario name → vehicle class.
VEHICLES: dict[str, type] = {
    "point": PointVehicle,
    "unicycle": UnicycleVehicle,
    "rc_truck": RCTruck,
    "uav": UAVehicle,
}
#: Models that move in the plane only (``dim = 2``).
GROUND_VEHICLES = ("unicycle", "rc_truck")


def vehicle_parameters(name: str) -> tuple[str, ...]:
    """Names of the parameters :func:`make_vehicle` accepts for vehicle ``name``."""
    return tuple(f.name for f in fields(_vehicle_class(name)) if f.init)


def _vehicle_class(name: str) -> type:
    try:
        return VEHICLES[name]
    except KeyError:
        allowed = ", ".join(VEHICLES)
        raise ValueError(f"swarm.vehicle: unknown vehicle {name!r}; allowed: {allowed}") from None


def make_vehicle(name: str, /, **params: Any) -> Vehicle:
    """Build vehicle ``name`` ("point", "unicycle", "rc_truck" or "uav") from keyword
    parameters.

    Raises
    ------
    ValueError
        For an unknown vehicle, unknown parameter names (with a close match when there is
        one), or a parameter outside its allowed range.
    """
    allowed = vehicle_parameters(name)
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        hints = []
        for key in unknown:
            close = difflib.get_close_matches(key, allowed, n=1)
            hints.append(f"{key!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise ValueError(
            f"swarm.vehicle: unknown parameter(s) for {name!r}: {', '.join(hints)}; "
            f"allowed: {', '.join(allowed)}"
        )
    return _vehicle_class(name)(**params)
