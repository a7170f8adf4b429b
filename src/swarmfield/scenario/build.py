"""Turning a validated :class:`Scenario` into engine values: a :class:`Model` and a first state.

This is the only place where configuration meets the engine; the engine never sees a dict.
"""

from __future__ import annotations

import numpy as np

from swarmfield.engine import Model, SwarmState
from swarmfield.fields.attraction import AttractionParams
from swarmfield.fields.avoidance import AvoidanceParams
from swarmfield.fields.formation import FormationParams
from swarmfield.reference import FixedReference, PathReference, Reference
from swarmfield.scenario.load import ScenarioError
from swarmfield.scenario.schema import Scenario, Spawn
from swarmfield.vehicles import make_vehicle
from swarmfield.vehicles.base import Vehicle


def build_vehicle(sc: Scenario) -> Vehicle:
    """The vehicle model of ``swarm.vehicle`` with the ``[vehicle]`` parameters it takes."""
    params = sc.vehicle.model_dump(exclude_none=True)
    if "steer_limit_deg" in params:
        params["steer_limit"] = float(np.deg2rad(params.pop("steer_limit_deg")))
    try:
        vehicle = make_vehicle(sc.swarm.vehicle, **params)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"vehicle: {exc}") from None
    if sc.dt > vehicle.max_dt:
        raise ScenarioError(
            f"dt = {sc.dt}: must be <= {vehicle.max_dt} s for vehicle {sc.swarm.vehicle!r}"
        )
    return vehicle


def build_formation(sc: Scenario) -> FormationParams:
    """:class:`FormationParams` from ``[formation]`` (resolved)."""
    f = sc.formation
    return FormationParams(
        widths=(f.alpha, f.beta),
        d_c=f.d_c,
        alpha_out=f.alpha_out,
        alpha_perp=f.alpha_perp,
        alpha_in=f.alpha_in,
        circulate=f.circulate,
        gradient=f.gradient or "unit",
        scale_length=f.scale_length,
        radius=f.radius,
        perp_literal=f.perp == "literal",
        n_perp_literal=f.n_perp == "literal",
        limiting=f.limiting,
        inner=f.inner or "s_in",
        alpha_attract=sc.attraction.alpha,
    )


def build_reference(sc: Scenario) -> Reference:
    """A fixed centre, or the ``[path]`` centre."""
    point = None if sc.attraction.point is None else tuple(sc.attraction.point)
    if sc.path is None:
        return FixedReference(tuple(sc.formation.center), sc.formation.orientation, point)
    p = sc.path
    return PathReference(
        waypoints=tuple(tuple(w) for w in p.waypoints),
        speed=p.speed,
        lead=p.lead,
        start=p.start,
        orient=p.orient,
        heading0=sc.formation.orientation,
        attract_fixed=point,
    )


def build_model(sc: Scenario) -> Model:
    """The engine :class:`Model` of a scenario."""
    a = sc.avoidance
    avoidance = None
    auto = None
    if a.enabled:
        auto = a.auto_fraction if a.distance == "auto" else None
        avoidance = AvoidanceParams(
            alpha=a.alpha,
            omega=a.omega,
            distance=6.0 if a.distance in (None, "auto") else float(a.distance),
            obstacle_distance=a.obstacle_distance,
            shape=a.shape or "unit",
            away=a.direction != "toward",
            normal_literal=a.normal == "literal",
            tol=a.tol,
            algorithm=a.algorithm,
        )
    t = sc.attraction
    attraction = AttractionParams(
        alpha=t.alpha,
        omega=t.omega,
        shape=t.shape or "unit",
        normal_literal=t.normal == "literal",
        gain=t.gain,
    )
    obstacles = sc.obstacles
    model = Model(
        formation=build_formation(sc),
        reference=build_reference(sc),
        vehicle=build_vehicle(sc),
        dt=sc.dt,
        avoidance=avoidance,
        attraction=attraction,
        obstacle_centers=np.array([o.center for o in obstacles], dtype=np.float64).reshape(-1, 2),
        obstacle_radii=np.array([o.radius for o in obstacles], dtype=np.float64),
        auto_fraction=auto,
        backend=sc.engine.backend,
    )
    if sc.engine.backend == "numba":  # fail before any work, not at the first step
        from swarmfield.compiled import unsupported

        reason = unsupported(model)
        if reason is not None:
            raise ScenarioError(
                f"engine.backend = 'numba': the compiled step does not support {reason}"
            )
    return model


def spawn_positions(spawn: Spawn, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` positions (count, 2) ft drawn for ``spawn`` from ``rng``."""
    c = np.asarray(spawn.center, dtype=np.float64)
    if spawn.kind == "uniform_disc":
        r = spawn.radius * np.sqrt(rng.random(count))
        th = rng.uniform(-np.pi, np.pi, count)
    elif spawn.kind == "ring":
        r = np.full(count, spawn.radius)
        th = rng.uniform(-np.pi, np.pi) + 2.0 * np.pi * np.arange(count) / count
    else:  # grid: a square lattice filling the disc, nearest points first
        side = int(np.ceil(np.sqrt(4.0 * count / np.pi))) + 2
        g = (np.arange(side) - (side - 1) / 2.0) * (2.0 * spawn.radius / side)
        pts = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
        order = np.argsort(np.einsum("nk,nk->n", pts, pts), kind="stable")
        return c + pts[order[:count]]
    return c + np.stack([r * np.cos(th), r * np.sin(th)], axis=1)


def spawn_headings(spawn_heading: str | float, count: int, rng: np.random.Generator) -> np.ndarray:
    """Initial headings (count,) rad."""
    if spawn_heading == "random":
        return rng.uniform(-np.pi, np.pi, count)
    return np.full(count, float(spawn_heading))


def initial_state(sc: Scenario, model: Model, rng: np.random.Generator) -> SwarmState:
    """The swarm at t = 0: ids 0 … count−1 in spawn order, all alive."""
    s = sc.swarm
    if s.positions is not None:
        pos = np.asarray(s.positions, dtype=np.float64)
        head = np.zeros(pos.shape[0]) if s.headings is None else np.asarray(s.headings, float)
    else:
        spawn = s.spawn or Spawn()
        pos = spawn_positions(spawn, s.n, rng)
        head = spawn_headings(spawn.heading, s.n, rng)
    n = pos.shape[0]
    return SwarmState(
        step=0,
        ids=np.arange(n, dtype=np.int64),
        alive=np.ones(n, dtype=bool),
        x=model.vehicle.initial_state(pos, head),
        next_id=n,
    )
