"""The stepping façade: a scenario, its model, its state and its random generator.

:class:`Simulation` is what a script or notebook drives by hand::

    sim = Simulation("paper-circle")
    sim.step(100)            # one second at dt = 0.01
    sim.frame()              # a pandas DataFrame of the swarm now

It owns the run's ``numpy.random.Generator`` (seeded from the scenario) and checks after each
step that the state is finite. Recording, plotting and files live in :mod:`swarmfield.run`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from swarmfield import engine
from swarmfield.engine import Diagnostics, Model, SwarmState
from swarmfield.reference import ReferenceState
from swarmfield.scenario.build import build_model, initial_state
from swarmfield.scenario.load import load_scenario
from swarmfield.scenario.schema import Scenario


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
        #: Index of the next scheduled event of ``scenario.events`` (events are applied
        #: between steps, in time order; see :mod:`swarmfield.events`).
        self.event_index = 0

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
        with np.errstate(over="ignore", invalid="ignore", under="ignore"):
            new, diag = engine.step(self.model, self.state)
        problem = engine.nonfinite_report(self.model, new)
        if problem is not None:
            raise NonFiniteStateError(
                f"{problem}; {engine.explain_nonfinite(self.model, self.state)}"
            )
        self.state = new
        self.diagnostics = diag
        return diag

    def step(self, n: int = 1) -> SwarmState:
        """Advance ``n`` steps and return the new state."""
        for _ in range(int(n)):
            self.advance()
        return self.state

    def evaluate(self) -> tuple[np.ndarray, Diagnostics]:
        """The velocity command (N, 2) at the current state, without stepping."""
        return engine.command(self.model, self.state.positions, self.state.alive, self.reference())

    # -- events (structural changes happen only between steps) ------------------------------
    def apply_due_events(self) -> list[object]:
        """Apply every scheduled event whose time has come; return those applied."""
        events = getattr(self.scenario, "events", None) or []
        applied: list[object] = []
        while self.event_index < len(events) and events[self.event_index].at <= self.t + 1e-9:
            from swarmfield.events import apply_event

            apply_event(self, events[self.event_index])
            applied.append(events[self.event_index])
            self.event_index += 1
        return applied

    def restore_events(self, event_index: int) -> None:
        """After restoring a checkpoint: re-apply the model part of the first ``event_index``
        events (parameter changes) without touching the restored state."""
        events = getattr(self.scenario, "events", None) or []
        if event_index:
            from swarmfield.events import replay_model

            replay_model(self, events[:event_index])
        self.event_index = event_index

    # -- inspection ---------------------------------------------------------------------------
    def frame(self):  # -> pandas.DataFrame
        """The swarm now, one row per robot (columns of the vehicle state plus id and alive)."""
        import pandas as pd

        df = pd.DataFrame(self.state.x, columns=list(self.model.vehicle.columns))
        df.insert(0, "robot", self.state.ids)
        df.insert(1, "t", self.t)
        df["alive"] = self.state.alive
        return df
