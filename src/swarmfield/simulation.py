"""The stepping façade: a scenario, its model, its state and its random generator.

:class:`Simulation` is what a script or notebook drives by hand::

    sim = Simulation("paper-circle")
    sim.step(100)            # one second at dt = 0.01
    sim.frame()              # a pandas DataFrame of the swarm now
    sim                      # Simulation('paper-circle', t = 1 s, 10 of 10 robots alive)

It owns the run's ``numpy.random.Generator`` (seeded from the scenario) and checks after each
step that the state is finite. Between steps a script may change the swarm (see
:mod:`swarmfield.events`)::

    sim.remove([3, 7])                   # robots lost
    sim.remove_group("trucks")           # a whole group lost
    sim.add([[25.0, 0.0]])               # a new robot (new id)
    sim.scatter(20.0)                    # loss of configuration
    sim.set({"formation.d_c": 15.0})     # any scenario parameter
    sim.schedule(at=30.0, remove=[2])    # or later, in time order

Recording, plotting and files live in :mod:`swarmfield.run`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from swarmfield import engine, events
from swarmfield.engine import Diagnostics, Model, SwarmState
from swarmfield.reference import ReferenceState
from swarmfield.scenario.build import build_model, initial_state
from swarmfield.scenario.load import load_scenario
from swarmfield.scenario.schema import Event, Scenario, set_problem


class NonFiniteStateError(FloatingPointError):
    """The state became NaN or infinite; the message names the robot, the time and the term."""


class Simulation:
    """A scenario being stepped. ``scenario`` is a preset name, a file, a dict or a Scenario."""

    def __init__(
        self,
        scenario: Scenario | str | Path | Mapping[str, Any] | None = None,
        *,
        overrides: tuple[str, ...] | list[str] = (),
    ) -> None:
        self.scenario: Scenario = load_scenario(scenario, overrides=overrides)
        self.rng = np.random.default_rng(self.scenario.seed)
        self.model: Model = build_model(self.scenario)
        self.state: SwarmState = initial_state(self.scenario, self.model, self.rng)
        self.diagnostics: Diagnostics | None = None
        #: The parameters now: the scenario with every ``set`` applied so far (no events).
        self.params: Scenario = events.base_params(self.scenario)
        #: The schedule: ``scenario.events`` in time order, plus :meth:`schedule`\d ones.
        self.events: list[Event] = sorted(self.scenario.events, key=lambda e: e.at)
        #: Index in :attr:`events` of the next event due (the checkpoint stores it).
        self.event_index = 0
        #: Every event applied so far, scheduled or immediate, with ``at`` = when it was applied.
        self.history: list[Event] = []

    # -- time ---------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Simulated time (s)."""
        return engine.time_of(self.model, self.state)

    @property
    def steps_total(self) -> int:
        """Steps in the scenario's duration."""
        return self.scenario.steps

    def reference(self) -> ReferenceState:
        """The formation centre, heading and attractive point now."""
        return self.model.reference.at(self.t)

    # -- stepping -----------------------------------------------------------------------------
    def advance(self) -> Diagnostics:
        """One step; returns the diagnostics of the command at the state before the step."""
        return self.advance_many(1)

    def advance_many(self, n: int) -> Diagnostics:
        """``n`` steps with no event in between, in one call of :func:`engine.advance` (the
        compiled backend runs them all in compiled code); the same states as ``n`` calls of
        :meth:`advance`. Returns the diagnostics of the last step."""
        with np.errstate(over="ignore", invalid="ignore", under="ignore"):
            new, diag = engine.advance(self.model, self.state, int(n))
        problem = engine.nonfinite_report(self.model, new)
        if problem is not None:
            taken = new.step - self.state.step
            if taken > 1:  # the last finite state, bitwise as the step-by-step run had it
                with np.errstate(over="ignore", invalid="ignore", under="ignore"):
                    self.state = engine.advance(self.model, self.state, taken - 1)[0]
            raise NonFiniteStateError(
                f"{problem}; {engine.explain_nonfinite(self.model, self.state)}"
            )
        self.state = new
        self.diagnostics = diag
        return diag

    def next_event_step(self) -> int | None:
        """The step at which the next scheduled event applies (None when there is none)."""
        if self.event_index >= len(self.events):
            return None
        return events.event_step(self.events[self.event_index].at, self.model.dt)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps, applying scheduled events between them (see :attr:`state`).

        Runs of steps with no event due run in one compiled call each.
        """
        left = int(n)
        while left > 0:
            self.apply_due_events()
            k = left
            ev = self.next_event_step()
            if ev is not None and ev > self.state.step:
                k = min(k, ev - self.state.step)
            self.advance_many(k)
            left -= k

    def evaluate(self) -> tuple[np.ndarray, Diagnostics]:
        """The velocity command (N, d) at the current state, without stepping."""
        s = self.state
        return engine.command(self.model, s.positions, s.alive, self.reference(), s.group)

    def diagnose(self) -> Diagnostics:
        """Nearest-neighbour distances and obstacle clearances (N,) ft of the command at the
        current state, without stepping (cheaper than :meth:`evaluate`)."""
        with np.errstate(over="ignore", invalid="ignore", under="ignore"):
            return engine.diagnose(self.model, self.state)

    def __repr__(self) -> str:
        s = self.state
        return (
            f"Simulation({self.scenario.name!r}, t = {self.t:.6g} s, "
            f"{int(s.alive.sum())} of {s.n} robots alive)"
        )

    # -- events (structural changes happen only between steps) ------------------------------
    def apply_due_events(self) -> list[Event]:
        """Apply every scheduled event whose time has come; return those applied."""
        applied: list[Event] = []
        dt = self.scenario.dt
        while (
            self.event_index < len(self.events)
            and events.event_step(self.events[self.event_index].at, dt) <= self.state.step
        ):
            e = self.events[self.event_index]
            self._apply(e)
            self.history.append(e.model_copy(update={"at": self.t}))
            applied.append(e)
            self.event_index += 1
        return applied

    def restore_events(self, event_index: int) -> None:
        """After restoring a checkpoint: re-apply the model part of the first ``event_index``
        events (parameter changes) without touching the restored state."""
        done = self.events[:event_index]
        self.params, self.model = events.replay_model(self.scenario, done)
        dt = self.scenario.dt
        self.history = [e.model_copy(update={"at": events.event_step(e.at, dt) * dt}) for e in done]
        self.event_index = event_index

    def schedule(self, event: Event | Mapping[str, Any] | None = None, /, **fields: Any) -> Event:
        """Schedule an event (an :class:`Event`, a dict, or its fields as keywords)::

            sim.schedule(at=30.0, remove=[3, 7])
            sim.schedule({"at": 45.0, "set": {"formation.d_c": 15.0}})

        It runs between steps in time order (after events already scheduled for the same time).
        Its keys are checked now; ``set`` values are validated when it is applied.
        """
        e = events.parse_event(dict(fields) if event is None else event)
        if events.event_step(e.at, self.scenario.dt) < self.state.step:
            raise events.EventError(f"event at = {e.at!r}: in the past (t = {self.t:.6g} s)")
        problem = set_problem(e.set or {})
        if problem is not None:
            raise events.EventError(f"event set: {problem}")
        k = len(self.events)
        while k > self.event_index and self.events[k - 1].at > e.at:
            k -= 1
        self.events.insert(k, e)
        return e

    def apply(self, event: Mapping[str, Any] | Event | None = None, /, **fields: Any) -> Event:
        """Apply an event now (``at`` is ignored and may be left out); return it as applied."""
        data = dict(fields) if event is None else event
        if not isinstance(data, Event):
            data = {"at": self.t, **{k: v for k, v in dict(data).items() if k != "at"}}
        e = events.parse_event(data).model_copy(update={"at": self.t})
        self._apply(e)
        self.history.append(e)
        return e

    def _apply(self, e: Event) -> None:
        self.state, self.params, self.model = events.apply_event(
            self.state, self.params, self.model, e, self.rng, self.t
        )

    def remove(self, ids: Iterable[int] | int) -> None:
        """Mark robots ``ids`` lost now (they stay in the state, frozen; ids are not reused)."""
        self.apply(
            remove=[int(ids)] if isinstance(ids, int | np.integer) else [int(i) for i in ids]
        )

    def remove_group(self, names: Iterable[str] | str) -> None:
        """Mark every live robot of the groups ``names`` lost now."""
        self.apply(remove_group=[names] if isinstance(names, str) else list(names))

    def add(
        self,
        positions: Any = None,
        headings: Any = None,
        *,
        count: int | None = None,
        spawn: Mapping[str, Any] | None = None,
        group: str | None = None,
    ) -> np.ndarray:
        """Add robots now, at ``positions`` (m, d) ft or drawn from ``spawn`` (the forms of
        ``[swarm]``, using the run's generator), to ``group`` (the first group by default).
        Returns the new robots' ids."""
        add: dict[str, Any] = {}
        if group is not None:
            add["group"] = group
        if positions is not None:
            d = self.model.dim
            add["positions"] = np.asarray(positions, dtype=np.float64).reshape(-1, d).tolist()
        if headings is not None:
            add["headings"] = np.asarray(headings, dtype=np.float64).reshape(-1).tolist()
        if count is not None:
            add["count"] = int(count)
        if spawn is not None:
            add["spawn"] = dict(spawn)
        first = self.state.next_id
        self.apply(add=add)
        return np.arange(first, self.state.next_id, dtype=np.int64)

    def scatter(self, radius: float) -> None:
        """Move every live robot by a random offset uniform in a disc of ``radius`` ft now."""
        self.apply(scatter={"radius": float(radius)})

    def set(self, updates: Mapping[str, Any] | None = None, /, **kwargs: Any) -> None:
        """Change scenario parameters now by key path, e.g. ``sim.set({"formation.d_c": 15})``
        or ``sim.set(**{"formation.circulate": "cw"})``; the state is kept."""
        self.apply(set={**dict(updates or {}), **kwargs})

    # -- inspection ---------------------------------------------------------------------------
    def frame(self):  # -> pandas.DataFrame
        """The swarm now, one row per robot (columns of the vehicle state plus id and alive)."""
        import pandas as pd

        df = pd.DataFrame(self.state.x, columns=list(self.model.columns))
        df.insert(0, "robot", self.state.ids)
        df.insert(1, "t", self.t)
        df.insert(2, "group", np.asarray(self.model.group_names, dtype=object)[self.state.group])
        df["alive"] = self.state.alive
        return df
