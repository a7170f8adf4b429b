"""The scenario schema: what a scenario file may say, validated once at the boundary.

Every table forbids unknown keys; every number has its range. Units: feet, seconds, radians
(angles given in degrees say so in their key, e.g. ``steer_limit_deg``). ``mode = "literal"``
switches every erratum to the printed form of the paper; ``"corrected"`` (default) uses the
fixes documented in docs/paper-notes.md. Switches left unset are resolved from the mode, so the
resolved scenario (``DIR/scenario.toml``) states every choice explicitly.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, create_model, field_validator, model_validator

from swarmfield.scenario.keys import flatten_updates, set_key_problem

Finite = Annotated[float, Field(allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
#: |coordinate| bound (ft): float64 still resolves 1e-4 ft there; keeps ρ² far from overflow.
MAX_COORD = 1e12
Coord = Annotated[float, Field(ge=-MAX_COORD, le=MAX_COORD, allow_inf_nan=False)]
#: A point or offset: [x, y] in 2D, [x, y, z] in 3D (ft); checked against ``dim``.
Vec = Annotated[list[Coord], Field(min_length=2, max_length=3)]
Vec3 = Annotated[list[Finite], Field(min_length=3, max_length=3)]
VEHICLE_NAMES = ("point", "unicycle", "rc_truck", "uav")
VehicleName = Literal["point", "unicycle", "rc_truck", "uav"]
#: Vehicles that move in the plane only.
GROUND_VEHICLES = ("unicycle", "rc_truck")

MAX_ROBOTS = 10_000_000
#: Steps in a run at most (time = step·dt stays exact in float64 far beyond this).
MAX_STEPS = 1e12


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class Spawn(_Table):
    """Random initial placement (uses the run's seeded generator)."""

    #: "uniform_disc", "ring" and "grid" lie in the horizontal plane through ``center``;
    #: "uniform_ball" fills the ball (3D).
    kind: Literal["uniform_disc", "ring", "grid", "uniform_ball"] = "uniform_disc"
    center: Vec = [0.0, 0.0]
    radius: Annotated[float, Field(gt=0, le=MAX_COORD, allow_inf_nan=False)] = 15.0
    #: "random" (uniform in (−π, π]) or a fixed heading in rad for every robot.
    heading: Literal["random"] | Finite = "random"


class VehicleTable(_Table):
    """``[vehicle]``: parameters of the vehicle model (each model takes its own subset)."""

    kappa: Pos | None = None
    max_speed: Pos | None = None
    kp: Pos | None = None
    steer_limit_deg: Annotated[float, Field(gt=0, le=89)] | None = None
    wheelbase: Pos | None = None
    k_heading: Pos | None = None
    max_turn_rate: Pos | None = None
    heading_setpoint: Literal["atan2", "literal"] | None = None
    #: uav: ft/s² and ft/s.
    max_accel: Pos | None = None
    max_climb_rate: Pos | None = None


class VehicleSpec(VehicleTable):
    """A group's ``vehicle = { model = "rc_truck", kp = 5.0 }``: the model and its own
    parameters (over the scenario's ``[vehicle]``)."""

    model: VehicleName


class Formation(_Table):
    """``[formation]``: eq. (1)–(6). Table I α_A, α_B, α_C are alpha_out, alpha_perp, alpha_in."""

    center: Vec = [0.0, 0.0]
    alpha: Pos = 3.0910
    beta: Pos = 3.0910
    d_c: Pos = 10.0
    alpha_out: Pos = 0.2
    alpha_perp: Pos = 0.001
    alpha_in: Pos = 1.0
    circulate: Literal["ccw", "cw", "none"] = "ccw"
    #: Orientation (rad) of the formation frame for a fixed centre; a path overrides it.
    orientation: Finite = 0.0
    gradient: Literal["raw", "unit", "scaled", "radial"] | None = None
    scale_length: Pos | None = None
    radius: Literal["elliptical", "euclidean"] = "elliptical"
    perp: Literal["rotated", "literal"] | None = None
    n_perp: Literal["squared", "literal"] | None = None
    limiting: bool = True
    inner: Literal["s_in", "s_attract"] | None = None
    #: 3D (``dim = 3``): γ of the trivariate normal (1/ft², default β), the shape ("ring": a
    #: band in the plane with normal ``plane_normal``, in the formation frame; "shell": the
    #: ellipsoid surface) and the steepness of the ring's plane term (1/ft).
    gamma: Pos | None = None
    shape: Literal["ring", "shell"] = "ring"
    plane_normal: Vec3 = [0.0, 0.0, 1.0]
    alpha_plane: Pos = 1.0

    @field_validator("plane_normal")
    @classmethod
    def _normal(cls, v: list[float]) -> list[float]:
        if not any(x != 0.0 for x in v):
            raise ValueError("plane_normal must not be [0, 0, 0]")
        return v


class Avoidance(_Table):
    """``[avoidance]``: eq. (9)–(11), robots and obstacles."""

    enabled: bool = True
    alpha: Pos = 8.0
    omega: Pos = 0.005
    #: ft, or "auto": a fraction of the even spacing of the live robots on the band.
    distance: Pos | Literal["auto"] | None = None
    auto_fraction: Annotated[float, Field(gt=0, le=1.5)] = 0.95
    #: ft: obstacles repel from this distance, measured by ``obstacle_measure``.
    obstacle_distance: Pos | None = None
    #: "surface": the clearance to the obstacle's surface; "center": to its centre (printed).
    obstacle_measure: Literal["surface", "center"] | None = None
    shape: Literal["unit", "gradient"] | None = None
    direction: Literal["away", "toward"] | None = None
    normal: Literal["squared", "literal"] | None = None
    tol: Annotated[float, Field(ge=0, lt=0.01)] = 1e-9
    algorithm: Literal["auto", "allpairs", "celllist"] = "auto"


class Attraction(_Table):
    """``[attraction]``: eq. (12)–(14); acts when there is a target (a path or ``point``)."""

    alpha: Pos = 20.0
    omega: Pos = 0.05
    shape: Literal["unit", "gradient"] | None = None
    normal: Literal["squared", "literal"] | None = None
    gain: NonNeg = 1.0
    #: A fixed attractive point (ft); without it the point is ``path.lead`` ahead on the path.
    point: Vec | None = None


def _placement_problem(
    where: str,
    count: int | None,
    spawn: Spawn | None,
    positions: list | None,
    headings: list | None,
) -> str | None:
    """Why a placement (``count`` + ``spawn``, or ``positions`` [+ ``headings``]) is invalid."""
    if positions is not None and spawn is not None:
        return f"{where}spawn and {where}positions are mutually exclusive; give one"
    if positions is None:
        if count is None:
            return f"{where}count is required with {where}spawn (allowed: 1 to {MAX_ROBOTS})"
        if headings is not None:
            return f"{where}headings needs {where}positions"
        return None
    if len(positions) == 0:
        return f"{where}positions is empty; give at least one [x, y]"
    if count is not None and count != len(positions):
        return f"{where}count = {count} but {where}positions has {len(positions)} rows"
    if headings is not None and len(headings) != len(positions):
        return f"{where}headings has {len(headings)} values for {len(positions)} positions"
    return None


class _Placed(_Table):
    """A table that places robots: ``count`` + ``spawn``, or ``positions`` [+ ``headings``]
    (its subclasses declare those fields, in their own order)."""

    @model_validator(mode="after")
    def _placement(self) -> _Placed:
        problem = _placement_problem("", self.count, self.spawn, self.positions, self.headings)
        if problem is not None:
            raise ValueError(problem)
        return self

    @property
    def n(self) -> int:
        """Number of robots placed."""
        return len(self.positions) if self.positions is not None else int(self.count or 0)


def _override_table(model: type[BaseModel], name: str, shared: tuple[str, ...]):
    """``model`` with every field optional (None: the scenario's value), less ``shared``."""
    fields: dict[str, Any] = {
        k: (f.annotation | None, None) for k, f in model.model_fields.items() if k not in shared
    }
    return create_model(name, __base__=_Table, **fields)


FormationOverride = _override_table(Formation, "FormationOverride", ("center", "orientation"))
AvoidanceOverride = _override_table(Avoidance, "AvoidanceOverride", ())


class GroupTable(_Placed):
    """One ``[[swarm.groups]]`` entry: robots of one kind, with their own parameters.

    ``vehicle`` is a model name or ``{ model = "...", <its [vehicle] parameters> }``;
    ``formation`` and ``avoidance`` override keys of the scenario's tables for this group.
    """

    name: Annotated[
        str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$")
    ]
    count: Annotated[int, Field(ge=1, le=MAX_ROBOTS)] | None = None
    vehicle: VehicleName | VehicleSpec = "rc_truck"
    spawn: Spawn | None = None
    positions: list[Vec] | None = None
    headings: list[Finite] | None = None
    formation: FormationOverride | None = None
    avoidance: AvoidanceOverride | None = None

    @property
    def model(self) -> str:
        """The vehicle model's name."""
        return self.vehicle if isinstance(self.vehicle, str) else self.vehicle.model


class Swarm(_Table):
    """``[swarm]``: how many robots, which vehicle, where they start; or ``groups``."""

    count: Annotated[int, Field(ge=1, le=MAX_ROBOTS)] | None = None
    vehicle: VehicleName = "rc_truck"
    spawn: Spawn | None = None
    positions: list[Vec] | None = None
    headings: list[Finite] | None = None
    #: Several kinds of robots in one swarm (instead of count/vehicle/spawn/positions).
    groups: Annotated[list[GroupTable], Field(min_length=1)] | None = None

    @model_validator(mode="after")
    def _placement(self) -> Swarm:
        if self.groups is not None:
            given = sorted(
                {"count", "vehicle", "spawn", "positions", "headings"} & self.model_fields_set
            )
            if given:
                raise ValueError(
                    f"swarm.{given[0]} and swarm.groups are mutually exclusive; with groups, "
                    "give count, vehicle and spawn or positions in each group"
                )
            names = [g.name for g in self.groups]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ValueError(f"swarm.groups: the name {dup[0]!r} is given twice")
            return self
        problem = _placement_problem(
            "swarm.", self.count, self.spawn, self.positions, self.headings
        )
        if problem is not None:
            raise ValueError(problem)
        return self

    @property
    def n(self) -> int:
        """Number of robots at the start."""
        if self.groups is not None:
            return sum(g.n for g in self.groups)
        return len(self.positions) if self.positions is not None else int(self.count or 0)

    @property
    def group_names(self) -> tuple[str, ...]:
        """The groups' names (one group named "default" without ``groups``)."""
        return ("default",) if self.groups is None else tuple(g.name for g in self.groups)


class Path(_Table):
    """``[path]``: the virtual formation centre moves along ``waypoints`` at ``speed``."""

    waypoints: Annotated[list[Vec], Field(min_length=2)]
    speed: Pos
    #: Distance (ft) of the attractive point ahead of the centre along the path.
    lead: NonNeg = 5.0
    #: Time (s) the centre waits at the first waypoint before it moves.
    start: NonNeg = 0.0
    #: Turn the formation frame with the path direction.
    orient: bool = True
    #: "always": the attractive point is ``lead`` ahead even while the centre waits or has
    #: arrived; "moving": only while the centre moves (it circles a point, eq. (15), else).
    attract: Literal["always", "moving"] = "always"

    @field_validator("waypoints")
    @classmethod
    def _distinct(cls, w: list[list[float]]) -> list[list[float]]:
        for k in range(1, len(w)):
            if w[k] == w[k - 1]:
                raise ValueError(f"waypoints {k - 1} and {k} are the same point {w[k]}")
        return w


class Obstacle(_Table):
    """One ``[[obstacles]]`` entry: a disc of ``radius`` ft at ``center``."""

    center: Vec
    radius: Pos


class Sensing(_Table):
    """``[sensing]``: what each robot perceives of the others, and of the centre.

    Each robot broadcasts its position (with an error of standard deviation ``noise`` ft) and,
    with ``center = "estimated"``, its estimate of the formation's centre; another robot hears
    it when the two are within ``range`` ft, unless the message is lost (probability ``loss``
    per neighbour per step), ``delay`` s after it was sent. Avoidance uses only what is heard.
    Without a ``[sensing]`` table every robot knows every other robot and the centre exactly
    (the paper's centralised model).
    """

    range: Pos | None = None
    noise: NonNeg = 0.0
    delay: NonNeg = 0.0
    loss: Annotated[float, Field(ge=0, lt=1)] = 0.0
    #: "shared": every robot knows the centre and path; "estimated": only the leader does
    #: (``[leader]``), the others estimate it by consensus on the estimates they hear.
    center: Literal["shared", "estimated"] = "shared"
    #: Consensus gains (1/s) of the centre, velocity and heading estimates (dt · gain < 1).
    gain_center: Pos = 2.0
    gain_velocity: Pos = 2.0
    gain_heading: Pos = 2.0


class Leader(_Table):
    """``[leader]``: robots that know the reference, in order of succession: the first live
    one of ``ids`` is the leader; when it is lost the next live one takes over at once."""

    ids: Annotated[list[Annotated[int, Field(ge=0)]], Field(min_length=1)]

    @field_validator("ids")
    @classmethod
    def _distinct(cls, v: list[int]) -> list[int]:
        if len(set(v)) != len(v):
            raise ValueError(f"ids = {v}: an id is listed twice")
        return v


class EngineTable(_Table):
    """``[engine]``: how the step is computed (never what it computes)."""

    #: "numpy": the plain vectorised reference; "numba": the compiled fused step;
    #: "auto": numba where the model supports it, else numpy.
    backend: Literal["auto", "numpy", "numba"] = "auto"
    #: The skin (ft) of the fused step's neighbour list for large swarms: the list holds the
    #: pairs within cut-off + skin and is built again when a robot has moved half the skin.
    #: 0: no list (the cell list every step); "auto": the larger of 0.2 × the cut-off and the
    #: distance the fastest vehicle covers in 8 steps at its top speed, at most the cut-off.
    #: Changes the sums only in the order of their additions.
    neighbour_skin: NonNeg | Literal["auto"] = "auto"


class Record(_Table):
    """``[record]``: how the trajectory is streamed to disk."""

    chunk_frames: Annotated[int, Field(ge=1, le=1_000_000)] = 100


# -- events: changes applied between steps ----------------------------------------------------

#: Top-level tables an event's ``set`` may change; the others fix the run itself.
SETTABLE = ("formation", "avoidance", "attraction", "path", "obstacles", "vehicle")


class Addition(_Placed):
    """``add = {…}`` of an event: new robots, in the spawn forms of ``[swarm]``, joining
    ``group`` (the first group when not given)."""

    count: Annotated[int, Field(ge=1, le=MAX_ROBOTS)] | None = None
    spawn: Spawn | None = None
    positions: list[Vec] | None = None
    headings: list[Finite] | None = None
    group: str | None = None


class Scatter(_Table):
    """``scatter = {radius}``: each live robot displaced uniformly within a disc (run's rng)."""

    radius: Pos


class Event(_Table):
    """One ``[[events]]`` entry, applied between steps at the first step with t ≥ ``at`` s.

    Its actions run in this order: ``remove`` (ids of robots lost), ``remove_group`` (every
    live robot of the named groups lost), ``add`` (new robots, new ids), ``scatter`` (loss of
    configuration), ``set`` (scenario parameters by key path).
    """

    at: NonNeg
    remove: Annotated[list[Annotated[int, Field(ge=0)]], Field(min_length=1)] | None = None
    remove_group: Annotated[list[str], Field(min_length=1)] | None = None
    add: Addition | None = None
    scatter: Scatter | None = None
    #: ``{"formation.d_c" = 15.0, …}``: key paths of the scenario (nested tables are flattened).
    set: dict[str, Any] | None = None

    @field_validator("remove_group", mode="before")
    @classmethod
    def _one_group(cls, v: Any) -> Any:
        return [v] if isinstance(v, str) else v

    @model_validator(mode="after")
    def _something(self) -> Event:
        if all(
            v is None for v in (self.remove, self.remove_group, self.add, self.scatter, self.set)
        ):
            raise ValueError("nothing to do; give one of remove, remove_group, add, scatter, set")
        if self.set is not None and not flatten_updates(self.set):
            raise ValueError('set is empty; give KEY = VALUE pairs, e.g. "formation.d_c" = 15.0')
        if self.remove is not None and len(frozenset(self.remove)) != len(self.remove):
            raise ValueError(f"remove = {self.remove}: an id is listed twice")
        return self


def set_problem(updates: Any) -> str | None:
    """Why one of the keys of a ``set`` table cannot be set (the first), or None
    (:func:`.keys.set_key_problem` with this schema's :class:`Scenario` and :data:`SETTABLE`)."""
    for key in flatten_updates(updates):
        problem = set_key_problem(Scenario, SETTABLE, key)
        if problem is not None:
            return problem
    return None


def check_events(sc: Scenario) -> None:
    """Validate ``sc.events`` in time order against the swarm (robot ids, groups, the keys
    a ``set`` may change); the values a ``set`` gives are validated with the whole scenario
    (:func:`swarmfield.scenario.validate.check_set_events`).

    Raises ValueError naming the event (``events[k]``, its index in the file) and the key.
    """
    order = sorted(range(len(sc.events)), key=lambda k: sc.events[k].at)
    count = sc.swarm.n
    groups = sc.swarm.group_names
    removed: set[int] = set()
    for k in order:
        e, where = sc.events[k], f"events[{k}]"
        if e.at >= sc.duration:
            raise ValueError(
                f"{where}.at = {e.at!r}: must be < duration = {sc.duration!r} "
                "(the event would never happen)"
            )
        for i in e.remove or ():
            if i >= count:
                raise ValueError(
                    f"{where}.remove: unknown robot id {i}; at t = {e.at!r} s the ids are "
                    f"0 to {count - 1}"
                )
            if i in removed:
                raise ValueError(f"{where}.remove: robot {i} is already removed")
        removed.update(e.remove or ())
        for name in (*(e.remove_group or ()), *((e.add.group,) if e.add and e.add.group else ())):
            if name not in groups:
                raise ValueError(f"{where}: unknown group {name!r}; groups: {', '.join(groups)}")
        count += e.add.n if e.add is not None else 0
        problem = set_problem(e.set) if e.set is not None else None
        if problem is not None:
            raise ValueError(f"{where}.set: {problem}")


class Scenario(_Table):
    """A whole scenario file."""

    name: Annotated[
        str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$")
    ] = "scenario"
    description: str = ""
    mode: Literal["corrected", "literal"] = "corrected"
    duration: Pos = 60.0
    dt: Pos = 0.01
    record_every: Pos = 0.1
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = 1
    #: 2 (the paper: the plane) or 3 (the trivariate extension: every point has [x, y, z]).
    dim: Literal[2, 3] = 2
    swarm: Swarm
    vehicle: VehicleTable = VehicleTable()
    formation: Formation = Formation()
    avoidance: Avoidance = Avoidance()
    attraction: Attraction = Attraction()
    path: Path | None = None
    sensing: Sensing | None = None
    leader: Leader | None = None
    obstacles: list[Obstacle] = []
    record: Record = Record()
    #: Changes during the run, applied between steps in time order (see swarmfield.events).
    events: list[Event] = []
    engine: EngineTable = EngineTable()

    @model_validator(mode="after")
    def _times(self) -> Scenario:
        if self.duration < self.dt:
            raise ValueError(f"duration = {self.duration!r}: must be >= dt = {self.dt!r}")
        if self.duration / self.dt > MAX_STEPS:
            raise ValueError(
                f"duration = {self.duration!r}: must be <= {MAX_STEPS:.0e} steps of "
                f"dt = {self.dt!r} (it is {self.duration / self.dt:.3g})"
            )
        stride = self.record_every / self.dt
        if abs(stride - round(stride)) > 1e-6 * max(1.0, stride) or round(stride) < 1:
            raise ValueError(
                f"record_every = {self.record_every!r}: must be a whole multiple of "
                f"dt = {self.dt!r} (e.g. {max(1, round(stride)) * self.dt:.6g})"
            )
        return self

    @model_validator(mode="before")
    @classmethod
    def _origin_3d(cls, data: Any) -> Any:
        """With ``dim = 3``, a centre left out is [0, 0, 0] (not the 2D default)."""
        if not isinstance(data, dict) or data.get("dim") != 3:
            return data
        data = dict(data)

        def fill(table: Any) -> Any:
            if isinstance(table, dict) and "center" not in table:
                return {**table, "center": [0.0, 0.0, 0.0]}
            return table

        data["formation"] = fill(data.get("formation", {}))
        swarm = data.get("swarm")
        if isinstance(swarm, dict):
            swarm = dict(swarm)
            if isinstance(swarm.get("spawn"), dict):
                swarm["spawn"] = fill(swarm["spawn"])
            if isinstance(swarm.get("groups"), list):
                swarm["groups"] = [
                    {**g, "spawn": fill(g["spawn"])} if isinstance(g, dict) and "spawn" in g else g
                    for g in swarm["groups"]
                ]
            data["swarm"] = swarm
        if isinstance(data.get("events"), list):
            events = []
            for e in data["events"]:
                if isinstance(e, dict) and isinstance(e.get("add"), dict) and "spawn" in e["add"]:
                    e = {**e, "add": {**e["add"], "spawn": fill(e["add"]["spawn"])}}
                events.append(e)
            data["events"] = events
        return data

    @model_validator(mode="after")
    def _decentralised(self) -> Scenario:
        sn = self.sensing
        if sn is not None:
            k = sn.delay / self.dt
            if abs(k - round(k)) > 1e-6 * max(1.0, k):
                raise ValueError(
                    f"sensing.delay = {sn.delay!r}: must be a whole multiple of dt = {self.dt!r}"
                )
            if round(k) > 1000:
                raise ValueError(f"sensing.delay = {sn.delay!r}: at most 1000 steps of dt")
            for name in ("gain_center", "gain_velocity", "gain_heading"):
                if getattr(sn, name) * self.dt >= 1.0:
                    raise ValueError(
                        f"sensing.{name} = {getattr(sn, name)!r}: must be < 1/dt = "
                        f"{1.0 / self.dt:g} /s (the consensus step would overshoot)"
                    )
        estimated = sn is not None and sn.center == "estimated"
        if estimated and self.leader is None:
            raise ValueError(
                'sensing.center = "estimated" needs [leader] ids = [...]: the robots that know '
                "the reference"
            )
        if self.leader is not None:
            if not estimated:
                raise ValueError(
                    '[leader] needs [sensing] center = "estimated" (with "shared" every robot '
                    "knows the reference)"
                )
            n = self.swarm.n
            bad = [i for i in self.leader.ids if i >= n]
            if bad:
                raise ValueError(
                    f"leader.ids: unknown robot id {bad[0]}; at t = 0 the ids are 0 to {n - 1}"
                )
        return self

    @model_validator(mode="after")
    def _dimension(self) -> Scenario:
        for where, v in self.points():
            if len(v) != self.dim:
                raise ValueError(
                    f"{where} = {v}: needs {self.dim} coordinates for dim = {self.dim}"
                    + (" (set dim = 3 for 3D)" if len(v) == 3 else "")
                )
        if self.dim == 3:
            for where, model in self.vehicle_models():
                if model in GROUND_VEHICLES:
                    raise ValueError(
                        f"{where} = {model!r}: a ground vehicle; dim = 3 allows "
                        f"{', '.join(v for v in VEHICLE_NAMES if v not in GROUND_VEHICLES)}"
                    )
        else:
            spawns = [("swarm.spawn", self.swarm.spawn)] + [
                (f"swarm.groups[{k}].spawn", g.spawn) for k, g in enumerate(self.swarm.groups or [])
            ]
            for where, sp in spawns:
                if sp is not None and sp.kind == "uniform_ball":
                    raise ValueError(f"{where}.kind = 'uniform_ball' needs dim = 3")
            for k, g in enumerate(self.swarm.groups or []):
                if g.formation is not None and g.formation.shape == "shell":
                    raise ValueError(f"swarm.groups[{k}].formation.shape = 'shell' needs dim = 3")
            if self.formation.shape == "shell":
                raise ValueError("formation.shape = 'shell' needs dim = 3")
        for k in range(len(self.swarm.groups or [])):
            try:
                self.group_formation(k)
                self.group_avoidance(k)
            except ValueError as exc:
                raise ValueError(f"swarm.groups[{k}]: {exc}") from None
        return self

    def points(self) -> list[tuple[str, list[float]]]:
        """(key path, coordinates) of every point of the scenario (checked against dim)."""
        out: list[tuple[str, list[float]]] = [("formation.center", self.formation.center)]
        sw = self.swarm
        places = [("swarm", sw.spawn, sw.positions)] + [
            (f"swarm.groups[{k}]", g.spawn, g.positions) for k, g in enumerate(sw.groups or [])
        ]
        for where, spawn, positions in places:
            if spawn is not None:
                out.append((f"{where}.spawn.center", spawn.center))
            for j, p in enumerate(positions or []):
                out.append((f"{where}.positions[{j}]", p))
        if self.attraction.point is not None:
            out.append(("attraction.point", self.attraction.point))
        if self.path is not None:
            out += [(f"path.waypoints[{j}]", w) for j, w in enumerate(self.path.waypoints)]
        out += [(f"obstacles[{j}].center", o.center) for j, o in enumerate(self.obstacles)]
        for k, e in enumerate(self.events):
            if e.add is not None:
                if e.add.spawn is not None:
                    out.append((f"events[{k}].add.spawn.center", e.add.spawn.center))
                out += [(f"events[{k}].add.positions[{j}]", p) for j, p in
                        enumerate(e.add.positions or [])]  # fmt: skip
        return out

    def vehicle_models(self) -> list[tuple[str, str]]:
        """(key path, model name) of each group's vehicle."""
        if self.swarm.groups is None:
            return [("swarm.vehicle", self.swarm.vehicle)]
        return [(f"swarm.groups[{k}].vehicle", g.model) for k, g in enumerate(self.swarm.groups)]

    def group_formation(self, k: int) -> Formation:
        """Group k's formation: the scenario's, with the group's own keys over it."""
        base = self.formation
        groups = self.swarm.groups
        if groups is None or groups[k].formation is None:
            return base
        own = groups[k].formation.model_dump(exclude_none=True)
        return Formation.model_validate({**base.model_dump(), **own})

    def group_avoidance(self, k: int) -> Avoidance:
        """Group k's avoidance: the scenario's, with the group's own keys over it."""
        base = self.avoidance
        groups = self.swarm.groups
        if groups is None or groups[k].avoidance is None:
            return base
        own = groups[k].avoidance.model_dump(exclude_none=True)
        return Avoidance.model_validate({**base.model_dump(), **own})

    @model_validator(mode="after")
    def _events(self) -> Scenario:
        if self.events:
            check_events(self)
        return self

    @property
    def record_stride(self) -> int:
        """Steps between recorded frames."""
        return round(self.record_every / self.dt)

    @property
    def steps(self) -> int:
        """Number of fixed steps in ``duration``."""
        return math.floor(self.duration / self.dt + 1e-9)

    def resolved(self) -> Scenario:
        """A copy with every mode-dependent switch set explicitly."""
        lit = self.mode == "literal"
        f = self.formation
        form = f.model_copy(
            update={
                "gradient": f.gradient or ("raw" if lit else "unit"),
                "perp": f.perp or ("literal" if lit else "rotated"),
                "n_perp": f.n_perp or ("literal" if lit else "squared"),
                "inner": f.inner or ("s_attract" if lit and self.path is not None else "s_in"),
                "gamma": f.gamma if f.gamma is not None else f.beta,
            }
        )
        a = self.avoidance
        avoid = a.model_copy(
            update={
                "distance": a.distance if a.distance is not None else (f.d_c if lit else 6.0),
                "shape": a.shape or ("gradient" if lit else "unit"),
                "direction": a.direction or ("toward" if lit else "away"),
                "normal": a.normal or ("literal" if lit else "squared"),
                "obstacle_distance": a.obstacle_distance
                if a.obstacle_distance is not None
                else (f.d_c if lit else 2.0),
                "obstacle_measure": a.obstacle_measure or ("center" if lit else "surface"),
            }
        )
        t = self.attraction
        attract = t.model_copy(
            update={
                "shape": t.shape or ("gradient" if lit else "unit"),
                "normal": t.normal or ("literal" if lit else "squared"),
            }
        )
        veh = self.vehicle
        ground = any(m in GROUND_VEHICLES for _, m in self.vehicle_models())
        if ground or veh.heading_setpoint is not None:
            veh = veh.model_copy(
                update={"heading_setpoint": veh.heading_setpoint or ("literal" if lit else "atan2")}
            )
        return self.model_copy(
            update={"formation": form, "avoidance": avoid, "attraction": attract, "vehicle": veh}
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON/TOML types), ``None`` values left out (and, with groups, the
        single-swarm keys' defaults, which groups exclude)."""
        d = self.model_dump(mode="json", exclude_none=True)
        if self.swarm.groups is not None:
            d["swarm"].pop("vehicle", None)
        return d
