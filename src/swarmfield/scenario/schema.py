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

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

Finite = Annotated[float, Field(allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
#: |coordinate| bound (ft): float64 still resolves 1e-4 ft there; keeps ρ² far from overflow.
MAX_COORD = 1e12
Coord = Annotated[float, Field(ge=-MAX_COORD, le=MAX_COORD, allow_inf_nan=False)]
Vec = Annotated[list[Coord], Field(min_length=2, max_length=2)]

MAX_ROBOTS = 10_000_000
#: Steps in a run at most (time = step·dt stays exact in float64 far beyond this).
MAX_STEPS = 1e12


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class Spawn(_Table):
    """Random initial placement (uses the run's seeded generator)."""

    kind: Literal["uniform_disc", "ring", "grid"] = "uniform_disc"
    center: Vec = [0.0, 0.0]
    radius: Annotated[float, Field(gt=0, le=MAX_COORD, allow_inf_nan=False)] = 15.0
    #: "random" (uniform in (−π, π]) or a fixed heading in rad for every robot.
    heading: Literal["random"] | Finite = "random"


class Swarm(_Table):
    """``[swarm]``: how many robots, which vehicle, where they start."""

    count: Annotated[int, Field(ge=1, le=MAX_ROBOTS)] | None = None
    vehicle: Literal["point", "unicycle", "rc_truck"] = "rc_truck"
    spawn: Spawn | None = None
    positions: list[Vec] | None = None
    headings: list[Finite] | None = None

    @model_validator(mode="after")
    def _placement(self) -> Swarm:
        if self.positions is not None and self.spawn is not None:
            raise ValueError("swarm.spawn and swarm.positions are mutually exclusive; give one")
        if self.positions is None:
            if self.count is None:
                raise ValueError(
                    "swarm.count is required with swarm.spawn (allowed: 1 to 10000000)"
                )
            if self.headings is not None:
                raise ValueError("swarm.headings needs swarm.positions")
        else:
            if len(self.positions) == 0:
                raise ValueError("swarm.positions is empty; give at least one [x, y]")
            if self.count is not None and self.count != len(self.positions):
                raise ValueError(
                    f"swarm.count = {self.count} but swarm.positions has {len(self.positions)} rows"
                )
            if self.headings is not None and len(self.headings) != len(self.positions):
                raise ValueError(
                    f"swarm.headings has {len(self.headings)} values for "
                    f"{len(self.positions)} positions"
                )
        return self

    @property
    def n(self) -> int:
        """Number of robots at the start."""
        return len(self.positions) if self.positions is not None else int(self.count or 0)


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


class Avoidance(_Table):
    """``[avoidance]``: eq. (9)–(11), robots and obstacles."""

    enabled: bool = True
    alpha: Pos = 8.0
    omega: Pos = 0.005
    #: ft, or "auto": a fraction of the even spacing of the live robots on the band.
    distance: Pos | Literal["auto"] | None = None
    auto_fraction: Annotated[float, Field(gt=0, le=1.5)] = 0.95
    obstacle_distance: Pos = 2.0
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


class EngineTable(_Table):
    """``[engine]``: how the step is computed (never what it computes)."""

    #: "numpy": the plain vectorised reference; "numba": the compiled fused step;
    #: "auto": numba where the model supports it, else numpy.
    backend: Literal["auto", "numpy", "numba"] = "auto"


class Record(_Table):
    """``[record]``: how the trajectory is streamed to disk."""

    chunk_frames: Annotated[int, Field(ge=1, le=1_000_000)] = 100


# -- events (issue 6): changes applied between steps --------------------------------------------

#: Top-level tables an event's ``set`` may change; the others fix the run itself.
SETTABLE = ("formation", "avoidance", "attraction", "path", "obstacles", "vehicle")


class Addition(_Table):
    """``add = {…}`` of an event: new robots, in the spawn forms of ``[swarm]``."""

    count: Annotated[int, Field(ge=1, le=MAX_ROBOTS)] | None = None
    spawn: Spawn | None = None
    positions: list[Vec] | None = None
    headings: list[Finite] | None = None

    @model_validator(mode="after")
    def _placement(self) -> Addition:
        if self.positions is not None and self.spawn is not None:
            raise ValueError("spawn and positions are mutually exclusive; give one")
        if self.positions is None:
            if self.count is None:
                raise ValueError("count is required with spawn (allowed: 1 to 10000000)")
            if self.headings is not None:
                raise ValueError("headings needs positions")
            return self
        if len(self.positions) == 0:
            raise ValueError("positions is empty; give at least one [x, y]")
        if self.count is not None and self.count != len(self.positions):
            raise ValueError(f"count = {self.count} but positions has {len(self.positions)} rows")
        if self.headings is not None and len(self.headings) != len(self.positions):
            raise ValueError(
                f"headings has {len(self.headings)} values for {len(self.positions)} positions"
            )
        return self

    @property
    def n(self) -> int:
        """Number of robots added."""
        return len(self.positions) if self.positions is not None else int(self.count or 0)


class Scatter(_Table):
    """``scatter = {radius}``: each live robot displaced uniformly within a disc (run's rng)."""

    radius: Pos


class Event(_Table):
    """One ``[[events]]`` entry, applied between steps at the first step with t ≥ ``at`` s.

    Its actions run in this order: ``remove`` (ids of robots lost), ``add`` (new robots, new
    ids), ``scatter`` (loss of configuration), ``set`` (scenario parameters by key path).
    """

    at: NonNeg
    remove: Annotated[list[Annotated[int, Field(ge=0)]], Field(min_length=1)] | None = None
    add: Addition | None = None
    scatter: Scatter | None = None
    #: ``{"formation.d_c" = 15.0, …}``: key paths of the scenario (nested tables are flattened).
    set: dict[str, Any] | None = None

    @model_validator(mode="after")
    def _something(self) -> Event:
        if self.remove is None and self.add is None and self.scatter is None and self.set is None:
            raise ValueError("nothing to do; give one of remove, add, scatter, set")
        if self.set is not None and not flatten_updates(self.set):
            raise ValueError('set is empty; give KEY = VALUE pairs, e.g. "formation.d_c" = 15.0')
        if self.remove is not None and len(frozenset(self.remove)) != len(self.remove):
            raise ValueError(f"remove = {self.remove}: an id is listed twice")
        return self


def flatten_updates(updates: Any, prefix: str = "") -> dict[str, Any]:
    """``{"formation": {"d_c": 15}}`` and ``{"formation.d_c": 15}`` → ``{"formation.d_c": 15}``."""
    out: dict[str, Any] = {}
    for key, value in dict(updates).items():
        path = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out.update(flatten_updates(value, path + "."))
        else:
            out[path] = value
    return out


def _table_model(annotation: Any) -> type[BaseModel] | None:
    """The schema table of a field (``X`` or ``X | None``), None for a value or a list."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    if getattr(annotation, "__origin__", None) is list:
        return None
    for arg in getattr(annotation, "__args__", ()) or ():
        if isinstance(arg, type) and issubclass(arg, BaseModel):
            return arg
    return None


def set_key_problem(key: str) -> str | None:
    """Why ``key`` (a dotted path such as ``formation.d_c``) cannot be ``set``, or None."""
    import difflib

    parts = key.split(".")
    if parts[0] not in SETTABLE:
        if parts[0] in Scenario.model_fields:
            return f"{parts[0]!r} cannot change during a run; settable: {', '.join(SETTABLE)}"
        close = difflib.get_close_matches(parts[0], SETTABLE, n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else f"; settable: {', '.join(SETTABLE)}"
        return f"unknown key {key!r}{hint}"
    model: type[BaseModel] | None = Scenario
    for depth, part in enumerate(parts):
        where = ".".join(parts[:depth])
        if model is None:
            return f"unknown key {key!r}: {where} is a value, not a table"
        fields = model.model_fields
        if part not in fields:
            close = difflib.get_close_matches(part, list(fields), n=1, cutoff=0.6)
            if close:
                hint = ".".join([*parts[:depth], close[0]])
                return f"unknown key {key!r}; did you mean {hint!r}?"
            return f"unknown key {key!r}; {where} has: {', '.join(fields)}"
        model = _table_model(fields[part].annotation)
    return None


def apply_updates(data: dict[str, Any], updates: Any) -> dict[str, Any]:
    """A copy of the scenario dict ``data`` with each ``set`` key path assigned its value."""
    import copy

    out = copy.deepcopy(data)
    for key, value in flatten_updates(updates).items():
        node = out
        parts = key.split(".")
        for part in parts[:-1]:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        node[parts[-1]] = copy.deepcopy(value)
    return out


def check_events(sc: Scenario) -> None:
    """Validate ``sc.events`` in time order against the swarm and every parameter change.

    Raises ValueError naming the event (``events[k]``, its index in the file) and the key.
    """
    from swarmfield.scenario.load import ScenarioError, validate

    order = sorted(range(len(sc.events)), key=lambda k: sc.events[k].at)
    count = sc.swarm.n
    removed: set[int] = set()
    params: dict[str, Any] | None = None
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
        count += e.add.n if e.add is not None else 0
        if e.set is not None:
            for key in flatten_updates(e.set):
                problem = set_key_problem(key)
                if problem is not None:
                    raise ValueError(f"{where}.set: {problem}")
            if params is None:
                params = sc.model_dump(mode="json", exclude_none=True)
                params.pop("events", None)
            params = apply_updates(params, e.set)
            try:
                validate(params)
            except ScenarioError as exc:
                raise ValueError(f"{where}.set: {exc}") from None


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
    swarm: Swarm
    vehicle: VehicleTable = VehicleTable()
    formation: Formation = Formation()
    avoidance: Avoidance = Avoidance()
    attraction: Attraction = Attraction()
    path: Path | None = None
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
            }
        )
        a = self.avoidance
        avoid = a.model_copy(
            update={
                "distance": a.distance if a.distance is not None else (f.d_c if lit else 6.0),
                "shape": a.shape or ("gradient" if lit else "unit"),
                "direction": a.direction or ("toward" if lit else "away"),
                "normal": a.normal or ("literal" if lit else "squared"),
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
        if self.swarm.vehicle != "point" or veh.heading_setpoint is not None:
            veh = veh.model_copy(
                update={"heading_setpoint": veh.heading_setpoint or ("literal" if lit else "atan2")}
            )
        return self.model_copy(
            update={"formation": form, "avoidance": avoid, "attraction": attract, "vehicle": veh}
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data (JSON/TOML types), ``None`` values left out."""
        return self.model_dump(mode="json", exclude_none=True)
