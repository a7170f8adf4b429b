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
Vec = Annotated[list[Finite], Field(min_length=2, max_length=2)]

MAX_ROBOTS = 10_000_000


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class Spawn(_Table):
    """Random initial placement (uses the run's seeded generator)."""

    kind: Literal["uniform_disc", "ring", "grid"] = "uniform_disc"
    center: Vec = [0.0, 0.0]
    radius: Pos = 15.0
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
    auto_fraction: Annotated[float, Field(gt=0, le=1.5)] = 0.9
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


class Scenario(_Table):
    """A whole scenario file."""

    name: Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.\-]+$")] = (
        "scenario"
    )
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
    engine: EngineTable = EngineTable()

    @model_validator(mode="after")
    def _times(self) -> Scenario:
        if self.duration < self.dt:
            raise ValueError(f"duration = {self.duration} is shorter than dt = {self.dt}")
        stride = self.record_every / self.dt
        if abs(stride - round(stride)) > 1e-6 * max(1.0, stride) or round(stride) < 1:
            raise ValueError(
                f"record_every = {self.record_every} must be a whole multiple of dt = {self.dt}"
            )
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
