"""The parameters over a run: each event's time and the scenario in force after it.

A ``set`` event changes parameters by key path and is validated by re-validating the whole
scenario (:func:`updated_params`); :func:`timeline` lists, for each event in time order, when
it is applied (:func:`event_step`) and the parameters after it. Pure functions of the
scenario: the events' effect on a running swarm is :mod:`swarmfield.events`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from swarmfield.scenario.errors import EventError, ScenarioError
from swarmfield.scenario.keys import apply_updates, flatten_updates
from swarmfield.scenario.schema import Event, Scenario, set_problem
from swarmfield.scenario.validate import validate

__all__ = ["base_params", "event_step", "timeline", "updated_params"]


def event_step(at: float, dt: float) -> int:
    """Index of the step before which an event at ``at`` s is applied: the first t ≥ at."""
    return max(0, math.ceil((at - 1e-9) / dt))


def base_params(scenario: Scenario) -> Scenario:
    """The scenario's parameters at t = 0 (the scenario without its events)."""
    return scenario.model_copy(update={"events": []})


def updated_params(params: Scenario, updates: Mapping[str, Any]) -> Scenario:
    """``params`` with a ``set`` table applied, re-validated as a whole scenario."""
    flat = flatten_updates(updates)
    if not flat:
        raise EventError("set: nothing to set")
    problem = set_problem(flat)
    if problem is not None:
        raise EventError(f"set: {problem}")
    data = params.to_dict()
    data.pop("events", None)
    try:
        return validate(apply_updates(data, flat))
    except ScenarioError as exc:
        raise EventError(f"set: {exc}") from None


def timeline(
    scenario: Scenario, events: Sequence[Event] | None = None
) -> list[tuple[float, Event, Scenario]]:
    """(time applied s, event, parameters after it) for each event, in time order.

    ``events`` defaults to ``scenario.events``; pass :attr:`Simulation.history` for events
    applied from a script. The time applied is the first step at or after ``at``.
    """
    evs = sorted(scenario.events if events is None else events, key=lambda e: e.at)
    params = base_params(scenario)
    out = []
    for e in evs:
        if e.set is not None:
            params = updated_params(params, e.set)
        out.append((event_step(e.at, scenario.dt) * scenario.dt, e, params))
    return out
