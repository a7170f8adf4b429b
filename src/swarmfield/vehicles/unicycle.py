"""Unicycle vehicle: speed set directly, heading by a saturated proportional turn-rate loop.

A model between the holonomic point and the RC truck of Barnes et al., Sec. IV: the set points
of eq. (24)–(25) are tracked with speed v = v_sp (no lag) and turn rate
ω = clip(k_ψ·wrap(ψ_sp − ψ), ±ω_max) (eq. 27's heading error). With (v, ω) held over a step
the path is an exact circular arc (:func:`arc_eq21_23`, the bicycle kinematics at zero steer
offset). A ground vehicle: 2D only.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np

from swarmfield import _math as fm
from swarmfield._jit import driver, scalar
from swarmfield.vehicles.base import (
    COMMON_COLUMNS,
    PI,
    TWO_PI,
    UNICYCLE,
    FloatArray,
    array_step,
    blank_record,
    rest_state,
    step_rows,
    wrap,
)
from swarmfield.vehicles.setpoints import (
    HEADING_SETPOINTS,
    HeadingSetpoint,
    check_param,
    check_positive,
    clip,
    has_direction,
    heading_error_eq27,
    heading_setpoint_eq25,
    speed_setpoint_eq24,
)

SINC_EPS = 2.220446049250313e-16  # numpy.sinc evaluates sin(y)/y at y = eps where y = 0


@scalar
def arc_eq21_23(psi, distance, dpsi):
    """Exact displacement (dx, dy) ft along a circular arc: the integral of eq. (21)–(22) with
    the heading of eq. (23) changing uniformly by ``dpsi`` rad over the ground ``distance`` ft.

    distance·sinc(Δψ/2) along ψ + Δψ/2, sinc(u) = sin(u)/u (a straight line as Δψ → 0),
    evaluated as numpy.sinc does.
    """
    u = PI * (dpsi / TWO_PI)
    if u == 0.0:
        u = SINC_EPS
    chord = distance * (fm.sin(u) / u)
    mid = psi + 0.5 * dpsi
    return chord * fm.cos(mid), chord * fm.sin(mid)


@scalar
def turn_rate_r(error, k_heading, max_turn_rate):
    """ω = clip(k_ψ·e, ±ω_max) (rad/s) for the wrapped heading error e (rad)."""
    return clip(k_heading * error, -max_turn_rate, max_turn_rate)


@scalar
def unicycle_step_row(row, cx, cy, cz, V):
    """One robot's new full row: v = v_sp (eq. 24), ω = clip(k_ψ e, ±ω_max) with
    e = wrap(ψ_sp − ψ) (eq. 25, 27), then the exact arc of length v·dt turning ω·dt."""
    x, y, psi = row[0], row[1], row[3]
    dt = V.dt
    v_sp = speed_setpoint_eq24(cx, cy, 0.0, V.kappa, V.max_speed)
    has = has_direction(cx, cy, 0.0)
    e = heading_error_eq27(heading_setpoint_eq25(cx, cy, psi, has, V.literal), psi)
    omega = turn_rate_r(e, V.k_heading, V.max_turn_rate)
    dpsi = omega * dt
    dx, dy = arc_eq21_23(psi, v_sp * dt, dpsi)
    return (
        x + dx, y + dy, 0.0, wrap(psi + dpsi), v_sp, omega,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    )  # fmt: skip


_here = sys.modules[__name__]


@driver
def _unicycle_rows(x, command, Vt, cmap, out):
    step_rows(_here.unicycle_step_row, x, command, Vt[0], cmap, out)


@driver
def _arc_rows(psi, distance, dpsi, dx, dy):
    for i in range(psi.size):
        dx[i], dy[i] = arc_eq21_23(psi[i], distance[i], dpsi[i])


def arc_displacement(
    heading: FloatArray, distance: FloatArray, dpsi: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Exact displacement (dx, dy) (N,) ft along circular arcs (:func:`arc_eq21_23`).

    ``heading`` (N,) rad at the start, ``distance`` (N,) signed arc length ft, ``dpsi`` (N,)
    heading change rad.
    """
    h, d, p = np.broadcast_arrays(
        np.asarray(heading, float), np.asarray(distance, float), np.asarray(dpsi, float)
    )
    h, d, p = (np.ascontiguousarray(a).reshape(-1) for a in (h, d, p))
    dx = np.empty(h.size)
    dy = np.empty(h.size)
    _arc_rows(h, d, p, dx, dy)
    shape = np.broadcast(np.asarray(heading), np.asarray(distance), np.asarray(dpsi)).shape
    return dx.reshape(shape), dy.reshape(shape)


@dataclass(frozen=True, slots=True)
class UnicycleVehicle:
    """Unicycle with a saturated P heading loop (a ground vehicle: 2D).

    Parameters
    ----------
    kappa : float
        κ of eq. (24), ft/s per field unit.
    max_speed : float
        Speed limit (ft/s).
    k_heading : float
        Heading gain k_ψ (1/s).
    max_turn_rate : float
        Turn-rate limit ω_max (rad/s).
    heading_setpoint : {"atan2", "literal"}
        Form of eq. (25); see :func:`swarmfield.vehicles.setpoints.heading_setpoint_eq25`.
    """

    kappa: float = 10.0
    max_speed: float = 20.0
    k_heading: float = 5.0
    max_turn_rate: float = 3.0
    heading_setpoint: HeadingSetpoint = "atan2"
    name: str = field(default="unicycle", init=False, repr=False)

    def __post_init__(self) -> None:
        for f in ("kappa", "max_speed", "k_heading", "max_turn_rate"):
            check_positive("UnicycleVehicle", f, getattr(self, f))
        check_param(
            "UnicycleVehicle",
            "heading_setpoint",
            self.heading_setpoint,
            "one of " + ", ".join(HEADING_SETPOINTS),
            self.heading_setpoint in HEADING_SETPOINTS,
        )

    @property
    def columns(self) -> tuple[str, ...]:
        return (*COMMON_COLUMNS, "turn_rate")

    def state_columns(self, dim: int) -> tuple[str, ...]:
        if dim != 2:
            raise ValueError("vehicle 'unicycle' is a ground vehicle: dim must be 2")
        return self.columns

    @property
    def max_dt(self) -> float:
        """0.5 / k_ψ (0.1 s by default).

        The turn rate is held over a step, so an unsaturated heading error maps to
        e·(1 − k_ψ·dt) per step: monotone for dt ≤ 1/k_ψ, unstable beyond 2/k_ψ. At
        dt = 0.5/k_ψ each step halves the error (the continuous loop gives e^−0.5 ≈ 0.61).
        """
        return 0.5 / self.k_heading

    def initial_state(self, positions: FloatArray, headings: FloatArray) -> FloatArray:
        return rest_state(positions, headings, self.state_columns(np.asarray(positions).shape[-1]))

    def record(self, dt: float, dim: int) -> np.record:
        r = blank_record(UNICYCLE, dim, dt, self.kappa, self.max_speed)
        r.k_heading, r.max_turn_rate = self.k_heading, self.max_turn_rate
        r.literal = int(self.heading_setpoint == "literal")
        return r

    def step(self, state: FloatArray, command: FloatArray, dt: float) -> FloatArray:
        return unicycle_step(state, command, dt, self)


def unicycle_step(
    state: FloatArray, command: FloatArray, dt: float, params: UnicycleVehicle
) -> FloatArray:
    """Advance unicycles by ``dt`` s on the exact arc for held (v, ω).

    ``state`` (N, 5): x, y (ft), heading (rad), speed (ft/s), turn_rate (rad/s); ``command``
    (N, 2) the raw field vector. Returns the new state (heading wrapped to (−π, π]; turn_rate
    the ω used over the step).
    """
    return array_step(_unicycle_rows, params, state, command, dt, dim=2)
