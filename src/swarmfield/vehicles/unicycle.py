"""Unicycle vehicle: speed set directly, heading by a saturated proportional turn-rate loop.

A model between the holonomic point and the RC truck of Barnes et al., Sec. IV: the set points
of eq. (24)–(25) are tracked with speed v = v_sp (no lag) and turn rate
ω = clip(k_ψ·wrap(ψ_sp − ψ), ±ω_max). With (v, ω) held over a step the path is an exact
circular arc.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .base import COMMON_COLUMNS, HEADING, SPEED, FloatArray, X, Y, wrap_angle
from .setpoints import (
    HEADING_SETPOINTS,
    HeadingSetpoint,
    check_param,
    check_positive,
    check_state,
    heading_error,
    rest_state,
    speed_setpoint,
)

TURN_RATE = 4


def arc_displacement(
    heading: FloatArray, distance: FloatArray, dpsi: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Exact displacement (dx, dy) ft along a circular arc.

    Parameters
    ----------
    heading : (N,) float
        Heading at the start of the arc (rad).
    distance : (N,) float
        Signed arc length travelled (ft).
    dpsi : (N,) float
        Heading change over the arc (rad).

    Returns
    -------
    dx, dy : (N,) float
        ``distance·sinc(Δψ/2)`` along ψ + Δψ/2, where sinc(u) = sin(u)/u; exact also as
        Δψ → 0 (a straight line). Note ``np.sinc(x) = sin(πx)/(πx)``.
    """
    chord = distance * np.sinc(dpsi / (2.0 * np.pi))
    mid = heading + 0.5 * dpsi
    return chord * np.cos(mid), chord * np.sin(mid)


def turn_rate(error: FloatArray, k_heading: float, max_turn_rate: float) -> FloatArray:
    """ω = clip(k_ψ·e, ±ω_max) (rad/s) for heading error e (rad, already wrapped)."""
    return np.clip(k_heading * error, -max_turn_rate, max_turn_rate)


def unicycle_step(
    state: FloatArray, command: FloatArray, dt: float, params: UnicycleVehicle
) -> FloatArray:
    """Advance unicycles by ``dt`` s on the exact arc for held (v, ω).

    Parameters
    ----------
    state : (N, 5) float
        Columns x, y (ft), heading (rad), speed (ft/s), turn_rate (rad/s).
    command : (N, 2) float
        Raw field vector, dimensionless; gives v = v_sp (eq. 24) and ψ_sp (eq. 25).
    dt : float
        Step (s).
    params : UnicycleVehicle

    Returns
    -------
    (N, 5) float
        New state; heading wrapped to (−π, π]; turn_rate is the ω used over the step.
    """
    check_state(state, command, len(params.columns), dt)
    psi = state[:, HEADING]
    v = speed_setpoint(command, params.kappa, params.max_speed)
    e = heading_error(command, psi, params.heading_setpoint)
    omega = turn_rate(e, params.k_heading, params.max_turn_rate)
    dpsi = omega * dt
    dx, dy = arc_displacement(psi, v * dt, dpsi)
    out = np.empty_like(state, dtype=np.float64)
    out[:, X] = state[:, X] + dx
    out[:, Y] = state[:, Y] + dy
    out[:, HEADING] = wrap_angle(psi + dpsi)
    out[:, SPEED] = v
    out[:, TURN_RATE] = omega
    return out


@dataclass(frozen=True, slots=True)
class UnicycleVehicle:
    """Unicycle with a saturated P heading loop.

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
        Form of eq. (25); see :func:`swarmfield.vehicles.point.heading_setpoint`.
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

    @property
    def max_dt(self) -> float:
        """0.5 / k_ψ (0.1 s by default).

        The turn rate is held over a step, so an unsaturated heading error maps to
        e·(1 − k_ψ·dt) per step: monotone for dt ≤ 1/k_ψ, unstable beyond 2/k_ψ. At
        dt = 0.5/k_ψ each step halves the error (the continuous loop gives e^−0.5 ≈ 0.61).
        """
        return 0.5 / self.k_heading

    def initial_state(self, positions: FloatArray, headings: FloatArray) -> FloatArray:
        return rest_state(positions, headings, len(self.columns))

    def step(self, state: FloatArray, command: FloatArray, dt: float) -> FloatArray:
        return unicycle_step(
            np.asarray(state, dtype=np.float64), np.asarray(command, dtype=np.float64), dt, self
        )
