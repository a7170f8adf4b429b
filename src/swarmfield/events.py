"""Events: members lost and added, formation disturbed, parameters changed — between steps only.

Barnes et al., Sec. I: "The swarm should be able to recover and reconfigure itself in the event
of loss of a team member, loss of configuration or addition of a new team member", and the
formation must be "reconfigurable based on given and dynamically changing parameters".

An :class:`~swarmfield.scenario.schema.Event` (``[[events]]`` in a scenario file, or
:meth:`Simulation.schedule` from a script) is applied before the first step whose time is at
or after its ``at``. Its actions run in the order ``remove``, ``add``, ``scatter``, ``set``:

- ``remove``: the robots are marked lost (``alive = False``); their rows stay, frozen, and are
  still recorded; ids are never reused. ``remove_group``: every live robot of those groups.
- ``add``: new rows appended at rest (``vehicle.initial_state`` of their group, ``add.group``,
  the first group by default), ids from ``next_id`` on; ``spawn`` draws from the run's
  generator, like ``[swarm]``.
- ``scatter``: every live robot moved by a random offset uniform in a disc (a ball in 3D) of
  ``radius`` ft (the run's generator); headings, speeds and internal states are kept.
- ``set``: scenario parameters by key path, validated by re-validating the whole scenario, then
  the model is rebuilt (:func:`swarmfield.scenario.build.build_model`) and the state is kept.
  A new ``path.waypoints`` starts the centre on the new path at the event (after waiting
  ``path.start`` s); any other change keeps the centre's progress along its path.

The state functions here are pure (a :class:`SwarmState` in, a new one out); rows are never
reordered; :func:`apply_event` and :func:`replay_model` (pure too) are what the
:class:`~swarmfield.simulation.Simulation` hooks call. The parameters over time are
:mod:`swarmfield.scenario.timeline`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from swarmfield.engine import Model, SwarmState
from swarmfield.reference import PathReference
from swarmfield.scenario.build import build_model, placement, rows_for, with_sensing
from swarmfield.scenario.errors import EventError, format_error
from swarmfield.scenario.keys import flatten_updates
from swarmfield.scenario.schema import Addition, Event, Scenario
from swarmfield.scenario.timeline import base_params, event_step, updated_params

__all__ = [
    "Event",
    "EventError",
    "add_robots",
    "addition_state",
    "apply_event",
    "base_params",
    "event_step",
    "parse_event",
    "rebuild_model",
    "remove_groups",
    "remove_robots",
    "replay_model",
    "scatter_robots",
    "updated_params",
]


# -- parsing ------------------------------------------------------------------------------------


class _Events(BaseModel):
    events: list[Event]


def parse_event(event: Event | Mapping[str, Any]) -> Event:
    """An :class:`Event` from a dict (TOML/JSON types); errors as one :class:`EventError` line."""
    if isinstance(event, Event):
        return event
    try:
        return _Events.model_validate({"events": [dict(event)]}).events[0]
    except ValidationError as exc:
        msg = format_error(exc, {"events": [dict(event)]})
        raise EventError(msg.replace("events[0]", "event", 1)) from None


# -- structural changes (pure) ------------------------------------------------------------------


def _rows(state: SwarmState, ids: Iterable[int]) -> np.ndarray:
    """Row of each id (ids are increasing: rows are appended, never reordered)."""
    want = np.asarray(list(ids), dtype=np.int64).reshape(-1)
    rows = np.searchsorted(state.ids, want)
    bad = (rows >= state.n) | (state.ids[np.minimum(rows, state.n - 1)] != want)
    if state.n == 0 or bad.any():
        unknown = int(want[bad][0]) if state.n else int(want[0])
        known = f"ids are {int(state.ids[0])} to {int(state.ids[-1])}" if state.n else "none"
        raise EventError(f"remove: unknown robot id {unknown}; {known}")
    return rows


def remove_robots(state: SwarmState, ids: Iterable[int]) -> SwarmState:
    """The robots ``ids`` marked lost; their rows stay (frozen by the engine)."""
    rows = _rows(state, ids)
    dead = rows[~state.alive[rows]]
    if dead.size:
        raise EventError(f"remove: robot {int(state.ids[dead[0]])} is already removed")
    alive = state.alive.copy()
    alive[rows] = False
    return replace(state, alive=alive)


def remove_groups(state: SwarmState, model: Model, names: Iterable[str]) -> SwarmState:
    """Every live robot of the groups ``names`` marked lost."""
    try:
        ks = [model.group_index(name) for name in names]
    except ValueError as exc:
        raise EventError(f"remove_group: {exc}") from None
    alive = state.alive & ~np.isin(state.group, ks)
    return replace(state, alive=alive)


def add_robots(state: SwarmState, x_new: np.ndarray, group: int = 0) -> SwarmState:
    """``x_new`` (m, k) appended as live robots of group ``group`` with ids ``next_id`` …
    ``next_id + m − 1``."""
    x_new = np.asarray(x_new, dtype=np.float64)
    m = x_new.shape[0]
    if x_new.ndim != 2 or x_new.shape[1] != state.x.shape[1]:
        raise EventError(f"add: state rows must be (m, {state.x.shape[1]}), got {x_new.shape}")
    return replace(
        state,
        ids=np.concatenate([state.ids, np.arange(state.next_id, state.next_id + m)]),
        alive=np.concatenate([state.alive, np.ones(m, dtype=bool)]),
        x=np.concatenate([state.x, x_new], axis=0),
        next_id=state.next_id + m,
        group=np.concatenate([state.group, np.full(m, group, dtype=np.int64)]),
    )


def addition_group(model: Model, add: Addition) -> int:
    """The group an ``add`` joins (the first one when it names none)."""
    if add.group is None:
        return 0
    try:
        return model.group_index(add.group)
    except ValueError as exc:
        raise EventError(f"add.group: {exc}") from None


def addition_state(model: Model, add: Addition, rng: np.random.Generator) -> np.ndarray:
    """State rows (m, k) at rest for an ``add`` table (``spawn`` draws from ``rng``)."""
    pos, head = placement(add.spawn, add.positions, add.headings, add.n, rng, model.dim)
    return rows_for(model, addition_group(model, add), pos, np.asarray(head, dtype=np.float64))


def scatter_robots(state: SwarmState, radius: float, rng: np.random.Generator) -> SwarmState:
    """Each live robot moved by an offset uniform in a disc (ball in 3D) of ``radius`` ft (in
    row order)."""
    live = np.flatnonzero(state.alive)
    x = state.x.copy()
    if state.dim == 3:
        v = rng.normal(size=(live.size, 3))
        v /= np.maximum(np.linalg.norm(v, axis=1), 1e-300)[:, None]
        x[live, :3] += v * (radius * np.cbrt(rng.random(live.size)))[:, None]
        return replace(state, x=x)
    r = radius * np.sqrt(rng.random(live.size))
    th = rng.uniform(-np.pi, np.pi, live.size)
    x[live, 0] += r * np.cos(th)
    x[live, 1] += r * np.sin(th)
    return replace(state, x=x)


# -- parameter changes --------------------------------------------------------------------------


def rebuild_model(
    old_params: Scenario, old_model: Model, new_params: Scenario, t: float, keys: Iterable[str]
) -> Model:
    """The model of ``new_params`` for a change at ``t`` s that set ``keys``.

    The reference keeps its timing: with the waypoints unchanged the centre keeps its arc length
    along the path (and continues at the new speed); new waypoints (or a new path) start at
    ``t`` + ``path.start``.
    """
    model = build_model(new_params)
    new_ref = model.reference
    if not isinstance(new_ref, PathReference) or new_params.path is None:
        return model
    old_ref = old_model.reference
    touched = any(k == "path" or k.startswith("path.") for k in keys)
    if isinstance(old_ref, PathReference) and old_params.path is not None:
        if not touched:
            start = old_ref.start
        elif new_params.path.waypoints == old_params.path.waypoints:
            s = min(old_ref.speed * max(0.0, t - old_ref.start), old_ref.length)
            start = t - s / new_ref.speed if s > 0.0 else old_ref.start
        else:
            start = t + new_params.path.start
    else:
        start = t + new_params.path.start
    return replace(model, reference=replace(new_ref, start=start))


# -- the Simulation hooks -----------------------------------------------------------------------


def apply_event(
    state: SwarmState,
    params: Scenario,
    model: Model,
    event: Event | Mapping[str, Any],
    rng: np.random.Generator,
    t: float,
) -> tuple[SwarmState, Scenario, Model]:
    """The state, parameters and model after applying ``event`` at ``t`` s (between steps):
    remove, add, scatter, then set. ``rng`` (the run's generator) draws the added and the
    scattered robots; on an error it is left as it was, and nothing else is changed."""
    e = parse_event(event)
    rng_state = rng.bit_generator.state
    try:  # all or nothing: a failing action leaves the rng as it was
        if e.remove is not None:
            state = remove_robots(state, e.remove)
        if e.remove_group is not None:
            state = remove_groups(state, model, e.remove_group)
        if e.add is not None:
            rows = addition_state(model, e.add, rng)
            first = state.n
            state = add_robots(state, rows, addition_group(model, e.add))
            state = with_sensing(model, state, first)
        if e.scatter is not None:
            state = scatter_robots(state, e.scatter.radius, rng)
        if e.set is not None:
            new = updated_params(params, e.set)
            model = rebuild_model(params, model, new, t, flatten_updates(e.set))
            params = new
    except Exception:
        rng.bit_generator.state = rng_state
        raise
    return state, params, model


def replay_model(scenario: Scenario, events: Iterable[Event]) -> tuple[Scenario, Model]:
    """The parameters and the model after the parameter changes of ``events`` (already
    applied, in order), as after a checkpoint restore."""
    params = base_params(scenario)
    model = build_model(params)
    for e in events:
        if e.set is not None:
            t = event_step(e.at, params.dt) * params.dt
            new = updated_params(params, e.set)
            model = rebuild_model(params, model, new, t, flatten_updates(e.set))
            params = new
    return params, model
