"""The engine: one fixed step of the whole swarm, and nothing else.

State is a struct of arrays (:class:`SwarmState`): stable robot ids, an ``alive`` mask and one
float64 vehicle-state block. :func:`command` forms the velocity command of eq. (15)/(16) for
every robot at once; :func:`step` advances the state by ``dt``. Neither knows about files,
plots, events or progress bars; :class:`swarmfield.simulation.Simulation` composes them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from swarmfield.fields.attraction import AttractionParams, attraction_distance, attraction_field
from swarmfield.fields.avoidance import AvoidanceParams, obstacle_avoidance, robot_avoidance
from swarmfield.fields.formation import FormationParams, formation_terms, ring_radius
from swarmfield.reference import Reference, ReferenceState
from swarmfield.vehicles.base import Vehicle

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

TERMS = ("out", "perp", "in", "robots", "obstacles", "attract")


@dataclass(frozen=True)
class Model:
    """Everything that stays fixed between structural changes: validated parameters only."""

    formation: FormationParams
    reference: Reference
    vehicle: Vehicle
    dt: float
    avoidance: AvoidanceParams | None = None
    attraction: AttractionParams | None = None
    obstacle_centers: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    obstacle_radii: FloatArray = field(default_factory=lambda: np.zeros(0))
    #: ``avoidance.distance = "auto"``: D = auto_fraction × the even neighbour chord on the band.
    auto_fraction: float | None = None
    #: ``engine.backend``: "numpy" (the vectorised reference), "numba" or "auto".
    backend: str = "auto"

    @property
    def dim(self) -> int:
        """Spatial dimension d."""
        return len(self.formation.widths)

    def avoidance_distance(self, n_alive: int) -> float:
        """The robot–robot avoidance distance D (ft) for ``n_alive`` live robots.

        A number keeps the paper's fixed D. With ``avoidance.distance = "auto"``, D is
        ``auto_fraction`` × the straight-line distance between neighbours spaced evenly on the
        band: the arc P/n (P = :func:`band_perimeter`) shortened to its chord,

            D = f · (P/n) · sin(π/n) / (π/n)      (= f · 2 r* sin(π/n) on a circle),

        with n = max(n_alive, 2). f < 1 keeps D feasible (neighbours at even spacing are just
        outside it), so a loss or an addition re-spaces the swarm around the band without
        pushing the ring off its radius; the sigmoid tail of S_avoid then equalises the gaps.
        """
        assert self.avoidance is not None
        if self.auto_fraction is None:
            return self.avoidance.distance
        n = max(int(n_alive), 2)
        chord = np.sin(np.pi / n) / (np.pi / n)
        return float(self.auto_fraction * band_perimeter(self.formation) / n * chord)


def band_perimeter(params: FormationParams) -> float:
    """Length (ft) of the band where S_in = S_out (Ramanujan's ellipse perimeter)."""
    r = ring_radius(params) or params.d_c
    w = np.asarray(params.widths[:2], dtype=np.float64)
    a, b = r, r * np.sqrt(w.min() / w.max())  # semi-axes of the elliptical radius ρ = r
    h = ((a - b) / (a + b)) ** 2
    return float(np.pi * (a + b) * (1.0 + 3.0 * h / (10.0 + np.sqrt(4.0 - 3.0 * h))))


@dataclass(frozen=True)
class SwarmState:
    """The swarm at one instant: rows are robots, never reordered or reused."""

    step: int
    ids: IntArray  # (N,) stable ids
    alive: BoolArray  # (N,) False once a robot is lost
    x: FloatArray  # (N, k) vehicle state, columns Vehicle.columns
    next_id: int

    @property
    def positions(self) -> FloatArray:
        """(N, 2) positions in ft (a view)."""
        return self.x[:, :2]

    @property
    def n(self) -> int:
        """Number of rows (live and lost)."""
        return self.ids.shape[0]


@dataclass(frozen=True)
class Diagnostics:
    """Per-robot by-products of a command evaluation (for metrics and guards)."""

    nearest: FloatArray  # (N,) ft to the nearest live neighbour (inf beyond the cut-off)
    clearance: FloatArray  # (N,) ft to the nearest obstacle surface (inf without obstacles)
    distance: float  # the avoidance distance D used (ft), nan without avoidance


def command_terms(
    model: Model, positions: FloatArray, alive: BoolArray, ref: ReferenceState
) -> tuple[dict[str, FloatArray], Diagnostics]:
    """Every term of eq. (15)/(16) for every robot, keyed by :data:`TERMS`, each (N, d)."""
    n = positions.shape[0]
    attract_d = None if ref.attract is None else attraction_distance(positions, ref.attract)
    terms = formation_terms(
        positions, ref.center, model.formation, heading=ref.heading, attract_distance=attract_d
    )
    zeros = np.zeros_like(positions)
    nearest = np.full(n, np.inf)
    clearance = np.full(n, np.inf)
    dist = float("nan")
    if model.avoidance is not None:
        dist = model.avoidance_distance(int(alive.sum()))
        terms["robots"], nearest = robot_avoidance(positions, alive, model.avoidance, distance=dist)
        if model.obstacle_radii.size:
            terms["obstacles"], clearance = obstacle_avoidance(
                positions, model.obstacle_centers, model.obstacle_radii, model.avoidance
            )
        else:
            terms["obstacles"] = zeros
    else:
        terms["robots"] = terms["obstacles"] = zeros
    if model.attraction is not None and ref.attract is not None:
        terms["attract"] = attraction_field(positions, ref.attract, model.attraction)
    else:
        terms["attract"] = zeros
    return terms, Diagnostics(nearest, clearance, dist)


def command(
    model: Model, positions: FloatArray, alive: BoolArray, ref: ReferenceState
) -> tuple[FloatArray, Diagnostics]:
    """The summed velocity command (N, d) of eq. (15)/(16); rows of lost robots are zero."""
    terms, diag = command_terms(model, positions, alive, ref)
    total = terms["out"] + terms["perp"] + terms["in"]
    total += terms["robots"] + terms["obstacles"] + terms["attract"]
    total[~alive] = 0.0
    return total, diag


def time_of(model: Model, state: SwarmState) -> float:
    """Simulated time (s) of ``state``: step × dt, never accumulated."""
    return state.step * model.dt


def step(model: Model, state: SwarmState) -> tuple[SwarmState, Diagnostics]:
    """Advance every live robot by one fixed step; lost robots keep their last state.

    Returns the new state and the diagnostics of the command that drove the step. With
    ``model.backend`` "numba" (or "auto" where :func:`swarmfield.compiled.unsupported` finds
    nothing) the compiled fused step runs; "numpy" (or "auto" otherwise) runs the vectorised
    reference below.
    """
    from swarmfield import compiled

    if compiled.use_fused(model):
        return compiled.advance(model, state, 1)
    ref = model.reference.at(time_of(model, state))
    u, diag = command(model, state.positions, state.alive, ref)
    x_new = model.vehicle.step(state.x, u, model.dt)
    if not state.alive.all():
        x_new = np.where(state.alive[:, None], x_new, state.x)
    return replace(state, step=state.step + 1, x=x_new), diag


def advance(model: Model, state: SwarmState, n: int) -> tuple[SwarmState, Diagnostics]:
    """Advance by ``n`` ≥ 1 steps; the same states as ``n`` calls of :func:`step`.

    Returns the state after the last step and the diagnostics of the command that drove it
    (at the state before it), as :func:`step` does for one step. No events apply in between:
    call it with n = the steps until the next recorded frame or event. If a step makes a live
    robot's state non-finite, it stops right after that step and returns that state (check it
    with :func:`nonfinite_report`; ``state.step`` says which step; with k = the steps taken,
    the last finite state is ``start`` for k = 1, else ``advance(model, start, k − 1)``,
    bitwise the same). The compiled backend runs all n steps in one call; the numpy backend
    loops over :func:`step`.
    """
    from swarmfield import compiled

    if compiled.use_fused(model):
        return compiled.advance(model, state, n)
    if int(n) < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    for _ in range(int(n)):
        state, diag = step(model, state)
        if nonfinite_report(model, state) is not None:
            break
    return state, diag


def nonfinite_report(model: Model, state: SwarmState) -> str | None:
    """If ``state`` has a non-finite value, a message naming the robot, the time and the term."""
    bad_rows = ~np.isfinite(state.x).all(axis=1) & state.alive
    if not bad_rows.any():
        return None
    k = int(np.flatnonzero(bad_rows)[0])
    t = time_of(model, state)
    return f"robot {int(state.ids[k])} has a non-finite state at t = {t:.6g} s"


def explain_nonfinite(model: Model, state: SwarmState) -> str:
    """Which field term is non-finite at ``state`` (called on the last finite state)."""
    ref = model.reference.at(time_of(model, state))
    with np.errstate(all="ignore"):
        terms, _ = command_terms(model, state.positions, state.alive, ref)
    for name in TERMS:
        bad = ~np.isfinite(terms[name]).all(axis=1) & state.alive
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            return f"term {name!r} is non-finite for robot {int(state.ids[k])}"
    return "every field term is finite; the vehicle model produced the non-finite state"
