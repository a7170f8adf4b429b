"""Validating a scenario: the schema, strictly, then the checks that need a built part.

Validation is strict at this boundary: a string is not a number (``dt = "0.01"``), a boolean
is not a number (``dt = true``) and a number is not a boolean. After the schema, the checks
that need a built part run here too, so that a scenario that validates also runs: the vehicle
takes every ``[vehicle]`` key given, ``dt`` is within the vehicle's ``max_dt``, an exact
neighbour sum (``avoidance.tol = 0``) has an algorithm that can do it, and every ``set``
event leaves a scenario that validates.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from pydantic import ValidationError

from swarmfield.scenario.errors import ScenarioError, format_error, show
from swarmfield.scenario.keys import apply_updates
from swarmfield.scenario.schema import Scenario

__all__ = ["check_runnable", "check_set_events", "validate"]


def validate(data: Mapping[str, Any]) -> Scenario:
    """Validate a dict against the schema (strictly: no string or boolean taken for a number)
    and the checks that need the vehicle; raise :class:`ScenarioError` with one line."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f"scenario: expected a table of keys, not {type(data).__name__}")
    data = _plain(data)
    try:
        sc = Scenario.model_validate(data, strict=True).resolved()
    except ValidationError as exc:
        raise ScenarioError(format_error(exc, data)) from None
    check_runnable(sc)
    check_set_events(sc)
    return sc


def check_set_events(sc: Scenario) -> None:
    """Each ``set`` event, applied in time order over the parameters before it, gives a
    scenario that validates (:func:`validate`); raises :class:`ScenarioError` naming the event
    (``events[k]``, its index in the file). The schema checks the rest of each event."""
    params: dict[str, Any] | None = None
    for k in sorted(range(len(sc.events)), key=lambda k: sc.events[k].at):
        e = sc.events[k]
        if e.set is None:
            continue
        if params is None:
            params = sc.model_dump(mode="json", exclude_none=True)
            params.pop("events", None)
        params = apply_updates(params, e.set)
        try:
            validate(params)
        except ScenarioError as exc:
            raise ScenarioError(f"events[{k}].set: {exc}") from None


def _plain(x: Any) -> Any:
    """Plain data: mappings as dicts, tuples as lists, numpy scalars and arrays as Python
    numbers and lists (so that strict validation judges values, not their container types)."""
    if isinstance(x, Mapping):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if type(x).__module__ == "numpy" and hasattr(x, "tolist"):
        return _plain(x.tolist())
    return x


def check_runnable(sc: Scenario) -> None:
    """The checks beyond the schema: ``[vehicle]`` keys, dt against the vehicle's max_dt, and
    the neighbour algorithm for ``avoidance.tol``. Raises :class:`ScenarioError`."""
    from swarmfield.vehicles import make_vehicle, vehicle_parameters

    name = sc.swarm.vehicle
    given = sc.vehicle.model_dump(exclude_none=True)
    allowed = set(vehicle_parameters(name))
    takes = [
        k for k in type(sc.vehicle).model_fields if (k[:-4] if k.endswith("_deg") else k) in allowed
    ]
    for key in given:
        param = key[:-4] if key.endswith("_deg") else key
        if param not in allowed:
            raise ScenarioError(
                f"vehicle.{key} = {show(given[key])}: not a parameter of the {name!r} vehicle "
                f"(swarm.vehicle); {name!r} takes {', '.join(takes) or 'no parameters'}"
            )
    params = {(k[:-4] if k.endswith("_deg") else k): v for k, v in given.items()}
    if "steer_limit" in params:
        params["steer_limit"] = math.radians(params["steer_limit"])
    try:
        vehicle = make_vehicle(name, **params)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"vehicle: {exc}") from None
    max_dt = float(vehicle.max_dt)
    if sc.dt > max_dt:
        raise ScenarioError(
            f"dt = {show(sc.dt)}: must be <= {max_dt:.6g} s, the largest step the "
            f"{name!r} vehicle integrates stably (see its max_dt)"
        )
    a = sc.avoidance
    if a.enabled and a.tol == 0.0 and a.normal != "literal":
        if a.algorithm == "celllist" or (a.algorithm == "auto" and _max_robots(sc) > 256):
            raise ScenarioError(
                f'avoidance.tol = 0: an exact sum needs avoidance.algorithm = "allpairs" '
                f"(got {a.algorithm!r} with up to {_max_robots(sc)} robots); or give tol > 0"
            )


def _max_robots(sc: Scenario) -> int:
    n = sc.swarm.n
    for e in getattr(sc, "events", None) or ():
        add = getattr(e, "add", None)
        n += add.n if add is not None else 0
    return n
