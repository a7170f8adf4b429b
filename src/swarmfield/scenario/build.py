"""Turning a validated :class:`Scenario` into engine values: a :class:`Model` and a first state.

This is the only place where configuration meets the engine; the engine never sees a dict.
A scenario with ``[swarm]`` alone has one group, named "default"; ``[[swarm.groups]]`` give
one :class:`~swarmfield.engine.Group` each, their ``formation`` and ``avoidance`` keys over the
scenario's, their ``vehicle`` parameters over ``[vehicle]``.
"""

from __future__ import annotations

import numpy as np

from swarmfield.engine import Group, Model, SwarmState
from swarmfield.fields.attraction import AttractionParams
from swarmfield.fields.avoidance import AvoidanceParams
from swarmfield.fields.formation import FormationParams
from swarmfield.reference import FixedReference, PathReference, Reference
from swarmfield.scenario.errors import ScenarioError
from swarmfield.scenario.schema import Avoidance, Formation, Scenario, Spawn
from swarmfield.sensing import SensingParams, initial_estimates
from swarmfield.vehicles import make_vehicle, vehicle_parameters
from swarmfield.vehicles.base import Vehicle


def _vehicle_params(table: dict, model: str, strict: bool, where: str) -> dict:
    """Keyword parameters of ``model`` from a ``[vehicle]``-like table (degrees → rad).

    ``strict``: a key the model does not take is an error (else it is left out: the
    scenario's ``[vehicle]`` applies to each group's model where it can)."""
    params = dict(table)
    if "steer_limit_deg" in params:
        params["steer_limit"] = float(np.deg2rad(params.pop("steer_limit_deg")))
    if not strict:
        allowed = set(vehicle_parameters(model))
        params = {k: v for k, v in params.items() if k in allowed}
    return params


def _make(model: str, params: dict, where: str, sc: Scenario) -> Vehicle:
    try:
        vehicle = make_vehicle(model, **params)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    if sc.dt > vehicle.max_dt:
        raise ScenarioError(f"dt = {sc.dt}: must be <= {vehicle.max_dt} s for vehicle {model!r}")
    return vehicle


def build_vehicle(sc: Scenario, k: int = 0) -> Vehicle:
    """The vehicle model of group ``k`` (``swarm.vehicle`` without groups) with the
    ``[vehicle]`` parameters it takes."""
    base = sc.vehicle.model_dump(exclude_none=True)
    groups = sc.swarm.groups
    if groups is None:
        return _make(sc.swarm.vehicle, _vehicle_params(base, sc.swarm.vehicle, True, ""), "vehicle",
                     sc)  # fmt: skip
    g = groups[k]
    model = g.model
    params = _vehicle_params(base, model, False, "vehicle")
    if not isinstance(g.vehicle, str):
        own = g.vehicle.model_dump(exclude_none=True)
        own.pop("model")
        params.update(_vehicle_params(own, model, True, f"swarm.groups[{k}].vehicle"))
    return _make(model, params, f"swarm.groups[{k}].vehicle", sc)


def _check_vehicle_keys(sc: Scenario) -> None:
    """With groups: every ``[vehicle]`` key must be taken by some group's model."""
    if sc.swarm.groups is None:
        return
    taken = {p for g in sc.swarm.groups for p in vehicle_parameters(g.model)}
    for key in sc.vehicle.model_dump(exclude_none=True):
        name = "steer_limit" if key == "steer_limit_deg" else key
        if name not in taken:
            models = ", ".join(sorted({g.model for g in sc.swarm.groups}))
            raise ScenarioError(f"vehicle.{key}: no vehicle of this swarm ({models}) takes it")


def formation_params(sc: Scenario, f: Formation) -> FormationParams:
    """:class:`FormationParams` from a (resolved) ``[formation]`` table."""
    widths = (f.alpha, f.beta) if sc.dim == 2 else (f.alpha, f.beta, f.gamma or f.beta)
    return FormationParams(
        widths=widths,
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
        shape=f.shape if sc.dim == 3 else "ring",
        plane_normal=tuple(f.plane_normal),
        alpha_plane=f.alpha_plane,
    )


def build_formation(sc: Scenario, k: int = 0) -> FormationParams:
    """:class:`FormationParams` of group ``k`` (the scenario's ``[formation]`` without groups)."""
    return formation_params(sc, sc.group_formation(k))


def avoidance_params(a: Avoidance) -> tuple[AvoidanceParams | None, float | None]:
    """:class:`AvoidanceParams` of a (resolved) ``[avoidance]`` table and its auto fraction."""
    if not a.enabled:
        return None, None
    auto = a.auto_fraction if a.distance == "auto" else None
    params = AvoidanceParams(
        alpha=a.alpha,
        omega=a.omega,
        distance=6.0 if a.distance in (None, "auto") else float(a.distance),
        obstacle_distance=2.0 if a.obstacle_distance is None else a.obstacle_distance,
        shape=a.shape or "unit",
        away=a.direction != "toward",
        normal_literal=a.normal == "literal",
        tol=a.tol,
        algorithm=a.algorithm,
        obstacle_measure=a.obstacle_measure or "surface",
    )
    return params, auto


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
        attract_moving=p.attract == "moving",
    )


def build_groups(sc: Scenario) -> tuple[Group, ...]:
    """One :class:`Group` per group of the scenario."""
    _check_vehicle_keys(sc)
    out = []
    for k, name in enumerate(sc.swarm.group_names):
        avoid, auto = avoidance_params(sc.group_avoidance(k))
        out.append(Group(name, build_formation(sc, k), build_vehicle(sc, k), avoid, auto))
    return tuple(out)


def sensing_key(seed: int) -> int:
    """The counter generator's key for a run of ``seed`` (a SeedSequence of the seed, apart
    from the run's own generator so that sensing leaves the spawn draws as they are)."""
    return int(np.random.SeedSequence([int(seed), 0x5E115]).generate_state(1, np.uint64)[0])


def build_sensing(sc: Scenario) -> SensingParams | None:
    """:class:`SensingParams` of ``[sensing]`` and ``[leader]`` (None without them)."""
    s = sc.sensing
    if s is None:
        return None
    return SensingParams(
        range=s.range,
        noise=s.noise,
        delay_steps=round(s.delay / sc.dt),
        loss=s.loss,
        estimated=s.center == "estimated",
        gain_center=s.gain_center,
        gain_velocity=s.gain_velocity,
        gain_heading=s.gain_heading,
        leaders=tuple(sc.leader.ids) if sc.leader is not None else (),
        key=sensing_key(sc.seed),
    )


def build_model(sc: Scenario) -> Model:
    """The engine :class:`Model` of a scenario."""
    t = sc.attraction
    attraction = AttractionParams(
        alpha=t.alpha,
        omega=t.omega,
        shape=t.shape or "unit",
        normal_literal=t.normal == "literal",
        gain=t.gain,
    )
    obstacles = sc.obstacles
    return Model(
        reference=build_reference(sc),
        dt=sc.dt,
        attraction=attraction,
        obstacle_centers=np.array([o.center for o in obstacles], dtype=np.float64).reshape(
            -1, sc.dim
        ),
        obstacle_radii=np.array([o.radius for o in obstacles], dtype=np.float64),
        backend=sc.engine.backend,
        neighbour_skin=None if sc.engine.neighbour_skin == "auto" else sc.engine.neighbour_skin,
        groups=build_groups(sc),
        sensing=build_sensing(sc),
    )


def spawn_positions(spawn: Spawn, count: int, rng: np.random.Generator, dim: int = 2) -> np.ndarray:
    """``count`` positions (count, dim) ft drawn for ``spawn`` from ``rng``.

    "uniform_disc", "ring" and "grid" lie in the horizontal plane through the centre (at its
    z in 3D); "uniform_ball" fills the ball of ``radius`` (3D).
    """
    c = np.asarray(spawn.center, dtype=np.float64)
    if spawn.kind == "uniform_ball":
        v = rng.normal(size=(count, 3))
        v /= np.maximum(np.linalg.norm(v, axis=1), 1e-300)[:, None]
        return c + v * (spawn.radius * np.cbrt(rng.random(count)))[:, None]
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
        flat = pts[order[:count]]
        return c + (flat if dim == 2 else np.column_stack([flat, np.zeros(count)]))
    flat = np.stack([r * np.cos(th), r * np.sin(th)], axis=1)
    return c + (flat if dim == 2 else np.column_stack([flat, np.zeros(count)]))


def spawn_headings(spawn_heading: str | float, count: int, rng: np.random.Generator) -> np.ndarray:
    """Initial headings (count,) rad."""
    if spawn_heading == "random":
        return rng.uniform(-np.pi, np.pi, count)
    return np.full(count, float(spawn_heading))


def placement(
    spawn: Spawn | None,
    positions: list | None,
    headings: list | None,
    count: int,
    rng: np.random.Generator,
    dim: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n, dim) ft and headings (n,) rad of robots placed as a ``[swarm]`` says."""
    if positions is not None:
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, dim)
        head = np.zeros(pos.shape[0]) if headings is None else np.asarray(headings, float)
        return pos, head
    sp = spawn or Spawn(center=[0.0] * dim)
    return spawn_positions(sp, count, rng, dim), spawn_headings(sp.heading, count, rng)


def rows_for(model: Model, k: int, positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
    """State rows (n, len(model.columns)) of group k's robots at rest: the group's vehicle
    columns filled, the other vehicles' columns 0."""
    own = model.groups[k].vehicle.initial_state(positions, headings)
    cols = model.columns
    out = np.zeros((own.shape[0], len(cols)))
    for j, c in enumerate(model.groups[k].vehicle.state_columns(model.dim)):
        out[:, cols.index(c)] = own[:, j]
    return out


def initial_state(sc: Scenario, model: Model, rng: np.random.Generator) -> SwarmState:
    """The swarm at t = 0: ids 0 … n−1 in spawn order, group after group, all alive."""
    s = sc.swarm
    blocks, groups = [], []
    if s.groups is None:
        pos, head = placement(s.spawn, s.positions, s.headings, s.n, rng, sc.dim)
        blocks.append(rows_for(model, 0, pos, head))
        groups.append(np.zeros(pos.shape[0], np.int64))
    else:
        for k, g in enumerate(s.groups):
            pos, head = placement(g.spawn, g.positions, g.headings, g.n, rng, sc.dim)
            blocks.append(rows_for(model, k, pos, head))
            groups.append(np.full(pos.shape[0], k, np.int64))
    x = np.concatenate(blocks, axis=0)
    n = x.shape[0]
    state = SwarmState(
        step=0,
        ids=np.arange(n, dtype=np.int64),
        alive=np.ones(n, dtype=bool),
        x=x,
        next_id=n,
        group=np.concatenate(groups),
        dim=sc.dim,
    )
    return with_sensing(model, state)


def with_sensing(model: Model, state: SwarmState, first: int = 0) -> SwarmState:
    """``state`` with the sensing arrays of rows ``first`` … (new robots) filled in: each
    estimate where its robot stands (the leaders' the reference), the histories as if the
    robots had stood still. Unchanged without sensing."""
    sp = model.sensing
    if sp is None:
        return state
    from dataclasses import replace

    from swarmfield.sensing import leader_row

    n, d = state.n, state.dim
    pos = state.positions[first:]
    head = state.x[first:, model.columns.index("heading")]
    new = initial_estimates(pos, head) if sp.estimated else np.zeros((n - first, 8))
    lead = leader_row(sp, state.ids, state.alive) if sp.estimated else -1
    if lead >= first:
        ref = model.reference.table(np.array([state.step * model.dt]))
        new[lead - first, :d] = ref.center[0]
        new[lead - first, 3 : 3 + d] = ref.velocity[0]
        new[lead - first, 6], new[lead - first, 7] = ref.cos[0], ref.sin[0]
    hist = np.zeros((sp.slots, n - first, 3))
    hist[:, :, :d] = pos
    ehist = np.broadcast_to(new, (sp.slots, *new.shape)).copy()
    if first == 0 or state.est is None:
        return replace(state, est=new, history=hist, est_history=ehist)
    return replace(
        state,
        est=np.concatenate([state.est, new]),
        history=np.concatenate([state.history, hist], axis=1),
        est_history=np.concatenate([state.est_history, ehist], axis=1),
    )
