"""The engine: one fixed step of the whole swarm, and nothing else.

State is a struct of arrays (:class:`SwarmState`): stable robot ids, an ``alive`` mask, each
robot's group and one float64 vehicle-state block. A :class:`Model` holds what stays fixed
between structural changes: one :class:`Group` per kind of robot (its formation, vehicle and
avoidance parameters), the reference, the attractive point and the obstacles.

:func:`step` and :func:`advance` run the compiled fused step (:mod:`swarmfield.compiled`);
:func:`command` and :func:`command_terms` give the velocity command of eq. (15)/(16) without
stepping. Every one of them evaluates the same per-robot functions of :mod:`swarmfield.fields`
and :mod:`swarmfield.vehicles`. None knows about files, plots, events or progress bars;
:class:`swarmfield.simulation.Simulation` composes them.

``backend = "numpy"`` composes the step from the public array functions instead (one call per
term and per vehicle model: slower, the same equations); "numba" and "auto" run the fused step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from swarmfield import compiled
from swarmfield.fields.attraction import AttractionParams
from swarmfield.fields.avoidance import AvoidanceParams
from swarmfield.fields.command import TERMS
from swarmfield.fields.formation import (
    FormationParams,
    band_perimeter,
    even_spacing,
)
from swarmfield.reference import Reference, ReferenceState
from swarmfield.sensing import SensingParams
from swarmfield.vehicles.base import Vehicle, union_columns

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

BACKENDS = ("auto", "numpy", "numba")

__all__ = [
    "BACKENDS",
    "TERMS",
    "Diagnostics",
    "Group",
    "Model",
    "SwarmState",
    "advance",
    "band_perimeter",
    "command",
    "command_terms",
    "diagnose",
    "explain_nonfinite",
    "nonfinite_report",
    "step",
    "time_of",
]


@dataclass(frozen=True)
class Group:
    """One kind of robot: a name, its formation, its vehicle and its avoidance.

    ``avoidance`` None: this group's robots feel no avoidance field (robots or obstacles);
    they are still seen by the others. ``auto_fraction``: ``avoidance.distance = "auto"``.
    """

    name: str
    formation: FormationParams
    vehicle: Vehicle
    avoidance: AvoidanceParams | None = None
    auto_fraction: float | None = None


@dataclass(frozen=True)
class Model:
    """Everything that stays fixed between structural changes: validated parameters only.

    A single-group model may be built from ``formation``, ``vehicle``, ``avoidance`` and
    ``auto_fraction`` alone; with ``groups`` those four name the first group's.
    """

    formation: FormationParams | None = None
    reference: Reference | None = None
    vehicle: Vehicle | None = None
    dt: float = 0.01
    avoidance: AvoidanceParams | None = None
    attraction: AttractionParams | None = None
    obstacle_centers: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    obstacle_radii: FloatArray = field(default_factory=lambda: np.zeros(0))
    #: ``avoidance.distance = "auto"``: D = auto_fraction × the even neighbour chord on the band.
    auto_fraction: float | None = None
    #: ``engine.backend``: "numba" / "auto" (the fused step) or "numpy" (the array drivers).
    backend: str = "auto"
    groups: tuple[Group, ...] = ()
    #: What each robot perceives (:mod:`swarmfield.sensing`); None: everything, exactly.
    sensing: SensingParams | None = None
    #: ``engine.neighbour_skin``: the skin (ft) of the fused step's neighbour list, kept over
    #: steps for large swarms (:mod:`swarmfield.neighbors.verlet`); 0: none (the cell list
    #: every step); None or "auto": :func:`swarmfield.compiled.skin_for` chooses it (at least
    #: 0.2 × the cut-off and 8 steps at the fastest vehicle's top speed, at most the cut-off).
    neighbour_skin: float | str | None = None

    def __post_init__(self) -> None:
        if not self.groups:
            if self.formation is None or self.vehicle is None:
                raise ValueError("Model: give formation and vehicle, or groups")
            g = Group("default", self.formation, self.vehicle, self.avoidance, self.auto_fraction)
            object.__setattr__(self, "groups", (g,))
        g0 = self.groups[0]
        for name in ("formation", "vehicle", "avoidance", "auto_fraction"):
            object.__setattr__(self, name, getattr(g0, name))
        dims = {g.formation.dim for g in self.groups}
        if len(dims) != 1:
            raise ValueError(f"groups: formations of {sorted(dims)} dimensions in one model")
        if self.backend not in BACKENDS:
            raise ValueError(f"engine.backend = {self.backend!r}; allowed: {', '.join(BACKENDS)}")
        skin = self.neighbour_skin
        if skin == "auto":
            object.__setattr__(self, "neighbour_skin", skin := None)
        if skin is not None and not (isinstance(skin, int | float) and 0.0 <= skin < math.inf):
            raise ValueError(f"engine.neighbour_skin = {skin!r}; allowed: finite ≥ 0 ft, or 'auto'")
        oc = np.asarray(self.obstacle_centers, dtype=np.float64).reshape(-1, self.dim)
        object.__setattr__(self, "obstacle_centers", oc)
        object.__setattr__(
            self, "obstacle_radii", np.asarray(self.obstacle_radii, dtype=np.float64).reshape(-1)
        )

    @property
    def dim(self) -> int:
        """Spatial dimension d (2 or 3)."""
        return self.groups[0].formation.dim

    @cached_property
    def columns(self) -> tuple[str, ...]:
        """Names of the state columns (the union of the groups' vehicle columns)."""
        return union_columns([g.vehicle for g in self.groups], self.dim)

    @cached_property
    def fixed_distances(self) -> FloatArray | None:
        """Each group's D (ft) when no group uses ``"auto"`` (None otherwise)."""
        if any(g.auto_fraction is not None for g in self.groups if g.avoidance is not None):
            return None
        return np.array(
            [np.nan if g.avoidance is None else g.avoidance.distance for g in self.groups]
        )

    @property
    def group_names(self) -> tuple[str, ...]:
        """The groups' names, in order (a robot's ``group`` indexes this)."""
        return tuple(g.name for g in self.groups)

    def group_index(self, name: str) -> int:
        """Index of group ``name``; ValueError naming the groups otherwise."""
        try:
            return self.group_names.index(name)
        except ValueError:
            raise ValueError(
                f"unknown group {name!r}; groups: {', '.join(self.group_names)}"
            ) from None

    def avoidance_distances(self, alive: BoolArray, group: IntArray) -> FloatArray:
        """The robot–robot avoidance distance D (ft) of each group for this live swarm.

        A number keeps the paper's fixed D. With ``avoidance.distance = "auto"``, D is
        ``auto_fraction`` × the straight-line distance between neighbours spread evenly on the
        band (:func:`~swarmfield.fields.formation.even_spacing`: the chord of the arc P/n on a
        ring, the triangular-lattice side on a shell), with n the live robots of every group
        on the same band. f < 1 keeps D feasible (neighbours at even spacing are just outside
        it), so a loss or an addition re-spaces the swarm around the band without pushing the
        ring off its radius. NaN for a group without avoidance.
        """
        fixed = self.fixed_distances
        if fixed is not None:
            return fixed
        out = np.full(len(self.groups), np.nan)
        live = np.bincount(np.asarray(group)[np.asarray(alive)], minlength=len(self.groups))
        for k, g in enumerate(self.groups):
            if g.avoidance is None:
                continue
            if g.auto_fraction is None:
                out[k] = g.avoidance.distance
                continue
            n = sum(int(live[j]) for j, h in enumerate(self.groups) if h.formation == g.formation)
            out[k] = g.auto_fraction * even_spacing(g.formation, n)
        return out

    def avoidance_distance(self, n_alive: int) -> float:
        """D (ft) of the first group for ``n_alive`` live robots all in that group."""
        alive = np.ones(int(n_alive), dtype=bool)
        return float(self.avoidance_distances(alive, np.zeros(int(n_alive), np.int64))[0])


@dataclass(frozen=True)
class SwarmState:
    """The swarm at one instant: rows are robots, never reordered or reused."""

    step: int
    ids: IntArray  # (N,) stable ids
    alive: BoolArray  # (N,) False once a robot is lost
    x: FloatArray  # (N, k) vehicle state, columns Model.columns
    next_id: int
    group: IntArray | None = None  # (N,) index into Model.groups (zeros when None)
    dim: int = 2  # the position columns are x[:, :dim]
    #: With sensing: each robot's estimate (N, 8) of the centre (ft), its velocity (ft/s) and
    #: the heading (unit vector; :data:`swarmfield.sensing.ESTIMATE_COLUMNS`), and the history
    #: rings (slots, N, 3) of positions and (slots, N, 8) of estimates (slot = step mod slots).
    est: FloatArray | None = None
    history: FloatArray | None = None
    est_history: FloatArray | None = None
    #: With the fused step's neighbour list (large swarms): each row's position (ft, z = 0 in
    #: 2D) when the list was last built, and the list's radius (ft) in column 3, (N, 4); NaN
    #: rows are in no list. Carried so that a run split into calls, or resumed from a
    #: checkpoint, adds every robot's terms in the same order (:mod:`swarmfield.compiled`).
    neighbour_ref: FloatArray | None = None

    def __post_init__(self) -> None:
        if self.group is None:
            object.__setattr__(self, "group", np.zeros(self.ids.shape[0], dtype=np.int64))

    @property
    def positions(self) -> FloatArray:
        """(N, dim) positions in ft (a view)."""
        return self.x[:, : self.dim]

    @property
    def n(self) -> int:
        """Number of rows (live and lost)."""
        return self.ids.shape[0]


@dataclass(frozen=True)
class Diagnostics:
    """Per-robot by-products of a command evaluation (for metrics and guards)."""

    nearest: FloatArray  # (N,) ft to the nearest live neighbour (inf beyond the cut-off)
    clearance: FloatArray  # (N,) ft to the nearest obstacle surface (inf without obstacles)
    distance: float  # the first group's avoidance distance D (ft), nan without avoidance
    distances: FloatArray | None = None  # (G,) each group's D (ft)


def time_of(model: Model, state: SwarmState) -> float:
    """Simulated time (s) of ``state``: step × dt, never accumulated."""
    return state.step * model.dt


def command_terms(
    model: Model,
    positions: FloatArray,
    alive: BoolArray,
    ref: ReferenceState,
    group: IntArray | None = None,
) -> tuple[dict[str, FloatArray], Diagnostics]:
    """Every term of eq. (15)/(16) at ``positions`` (N, d), keyed by :data:`TERMS`.

    Robots with ``alive`` False feel every term but exert no avoidance field (probes).
    ``group`` (N,) indexes :attr:`Model.groups` (all 0 when None).
    """
    if model.backend == "numpy":
        return _terms_arrays(model, positions, alive, ref, group)
    res, nearest, clearance, dists = compiled.terms(model, positions, alive, ref, group)
    return res, _diagnostics(nearest, clearance, dists)


def _diagnostics(nearest: FloatArray, clearance: FloatArray, dists: FloatArray) -> Diagnostics:
    return Diagnostics(nearest, clearance, float(dists[0]) if dists.size else np.nan, dists)


def _terms_arrays(
    model: Model,
    positions: FloatArray,
    alive: BoolArray,
    ref: ReferenceState,
    group: IntArray | None,
) -> tuple[dict[str, FloatArray], Diagnostics]:
    """:func:`command_terms` from the public array functions of :mod:`swarmfield.fields`,
    group by group (``backend = "numpy"``)."""
    from swarmfield.fields.attraction import attraction_distance, attraction_field
    from swarmfield.fields.avoidance import obstacle_avoidance, robot_avoidance
    from swarmfield.fields.formation import formation_terms

    p = np.ascontiguousarray(positions, dtype=np.float64)
    a = np.ascontiguousarray(alive, dtype=np.bool_)
    n = p.shape[0]
    g_of = np.zeros(n, np.int64) if group is None else np.asarray(group, dtype=np.int64)
    terms = {name: np.zeros_like(p) for name in TERMS}
    nearest = np.full(n, np.inf)
    clearance = np.full(n, np.inf)
    dists = model.avoidance_distances(a, g_of)
    rho = None if ref.attract is None else attraction_distance(p, ref.attract)
    for k, g in enumerate(model.groups):
        rows = np.flatnonzero(g_of == k)
        if rows.size == 0:
            continue
        f = formation_terms(
            p[rows], ref.center, g.formation, heading=ref.heading,
            attract_distance=np.zeros(rows.size) if rho is None else rho[rows],
        )  # fmt: skip
        for name in ("out", "perp", "in", "plane"):
            terms[name][rows] = f[name]
        if g.avoidance is not None:
            field, near = robot_avoidance(p, a, g.avoidance, distance=float(dists[k]))
            terms["robots"][rows] = field[rows]
            nearest[rows] = near[rows]
            if model.obstacle_radii.size:
                obs, clear = obstacle_avoidance(
                    p[rows], model.obstacle_centers, model.obstacle_radii, g.avoidance
                )
                terms["obstacles"][rows] = obs
                clearance[rows] = clear
        elif model.obstacle_radii.size:
            _, clearance[rows] = obstacle_avoidance(
                p[rows], model.obstacle_centers, model.obstacle_radii, AvoidanceParams()
            )
    if model.attraction is not None and ref.attract is not None:
        terms["attract"] = attraction_field(p, ref.attract, model.attraction)
    nearest[~a] = np.inf
    return terms, Diagnostics(nearest, clearance, float(dists[0]), dists)


def command(
    model: Model,
    positions: FloatArray,
    alive: BoolArray,
    ref: ReferenceState,
    group: IntArray | None = None,
) -> tuple[FloatArray, Diagnostics]:
    """The summed velocity command (N, d) of eq. (15)/(16); rows of lost robots are zero."""
    terms, diag = command_terms(model, positions, alive, ref, group)
    total = np.zeros_like(terms["out"])
    for name in TERMS:
        total += terms[name]
    total[~np.asarray(alive)] = 0.0
    return total, diag


def step(model: Model, state: SwarmState) -> tuple[SwarmState, Diagnostics]:
    """Advance every live robot by one fixed step; lost robots keep their last state.

    Returns the new state and the diagnostics of the command that drove the step.
    """
    return advance(model, state, 1)


def advance(model: Model, state: SwarmState, n: int) -> tuple[SwarmState, Diagnostics]:
    """Advance by ``n`` ≥ 1 steps; the same states as ``n`` calls of :func:`step`.

    Returns the state after the last step and the diagnostics of the command that drove it
    (at the state before it). No events apply in between: call it with n = the steps until
    the next recorded frame or event. If a step makes a live robot's state non-finite, it
    stops right after that step and returns that state (check it with
    :func:`nonfinite_report`; ``state.step`` says which step; with k = the steps taken, the
    last finite state is ``start`` for k = 1, else ``advance(model, start, k − 1)``, bitwise
    the same). The fused step runs all n steps in one compiled call.
    """
    if int(n) < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if model.backend == "numpy":
        return _advance_arrays(model, state, int(n))
    x, done, nearest, clearance, dists, sensed, nref = compiled.advance(model, state, int(n))
    est, hist, est_hist = sensed if sensed is not None else (None, None, None)
    new = SwarmState(
        state.step + done, state.ids, state.alive, x, state.next_id, state.group, state.dim,
        est, hist, est_hist, nref,
    )  # fmt: skip
    return new, _diagnostics(nearest, clearance, dists)


def diagnose(model: Model, state: SwarmState) -> Diagnostics:
    """The :class:`Diagnostics` of the command at ``state`` (the step from it is computed by
    the fused step and not kept), so a run needs no other compiled code."""
    _, _, nearest, clearance, dists, _, _ = compiled.advance(model, state, 1)
    return _diagnostics(nearest, clearance, dists)


def _advance_arrays(model: Model, state: SwarmState, n: int) -> tuple[SwarmState, Diagnostics]:
    """``backend = "numpy"``: each step composed from the public array functions."""
    diag = None
    for _ in range(n):
        ref = model.reference.at(time_of(model, state))
        u, diag = command(model, state.positions, state.alive, ref, state.group)
        x_new = state.x.copy()
        cols = model.columns
        for k, g in enumerate(model.groups):
            rows = np.flatnonzero((state.group == k) & state.alive)
            if rows.size == 0:
                continue
            own = [cols.index(c) for c in g.vehicle.state_columns(model.dim)]
            x_new[np.ix_(rows, own)] = g.vehicle.step(state.x[np.ix_(rows, own)], u[rows], model.dt)
        state = replace(state, step=state.step + 1, x=x_new)
        if nonfinite_report(model, state) is not None:
            break
    assert diag is not None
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
        terms, _ = command_terms(model, state.positions, state.alive, ref, state.group)
    for name in TERMS:
        bad = ~np.isfinite(terms[name]).all(axis=1) & state.alive
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            return f"term {name!r} is non-finite for robot {int(state.ids[k])}"
    return "every field term is finite; the vehicle model produced the non-finite state"
