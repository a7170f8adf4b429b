"""Holonomic point vehicle.

Barnes et al., Sec. IV: the raw field vector (v_x, v_y) becomes a speed set point
v_sp = κ·|v| limited to 20 ft/s (eq. 24) and a heading set point ψ_sp = tan⁻¹(v_y / v_x)
(eq. 25). The point vehicle needs no heading loop: it moves with the scaled field vector
itself, so its path is the integral curve of the field (what Sec. III's plots show).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .base import COMMON_COLUMNS, HEADING, SPEED, FloatArray, X, Y, wrap_angle
from .setpoints import (
    check_positive,
    check_state,
    command_direction,
    rest_state,
    speed_setpoint,
)


def point_velocity(command: FloatArray, kappa: float, max_speed: float) -> FloatArray:
    """Velocity (N, 2) ft/s: κ·command with its magnitude clipped to ``max_speed`` (eq. 24)."""
    unit, has = command_direction(command)
    v_sp = speed_setpoint(command, kappa, max_speed)
    return np.where(has[:, None], v_sp[:, None] * unit, kappa * command)


def point_step(
    state: FloatArray, command: FloatArray, dt: float, params: PointVehicle
) -> FloatArray:
    """Advance holonomic points by ``dt`` s: x ← x + dt·v, exact for a held command.

    Parameters
    ----------
    state : (N, 4) float
        Columns x, y (ft), heading (rad), speed (ft/s).
    command : (N, 2) float
        Raw field vector, dimensionless.
    dt : float
        Step (s).
    params : PointVehicle

    Returns
    -------
    (N, 4) float
        New state; heading is the direction of the velocity, kept where the command has no
        direction; speed = |v|.
    """
    check_state(state, command, len(params.columns), dt)
    v = point_velocity(command, params.kappa, params.max_speed)
    _, has = command_direction(command)
    out = np.empty_like(state, dtype=np.float64)
    out[:, X] = state[:, X] + dt * v[:, 0]
    out[:, Y] = state[:, Y] + dt * v[:, 1]
    out[:, HEADING] = wrap_angle(np.where(has, np.arctan2(v[:, 1], v[:, 0]), state[:, HEADING]))
    out[:, SPEED] = np.hypot(v[:, 0], v[:, 1])
    return out


@dataclass(frozen=True, slots=True)
class PointVehicle:
    """A holonomic point moving with the scaled field vector (no dynamics).

    Parameters
    ----------
    kappa : float
        κ of eq. (24), ft/s per field unit.
    max_speed : float
        Speed limit (ft/s).
    """

    kappa: float = 10.0
    max_speed: float = 20.0
    name: str = field(default="point", init=False, repr=False)

    def __post_init__(self) -> None:
        check_positive("PointVehicle", "kappa", self.kappa)
        check_positive("PointVehicle", "max_speed", self.max_speed)

    @property
    def columns(self) -> tuple[str, ...]:
        return COMMON_COLUMNS

    @property
    def max_dt(self) -> float:
        """No internal dynamics: any step is exact for a held command."""
        return float("inf")

    def initial_state(self, positions: FloatArray, headings: FloatArray) -> FloatArray:
        return rest_state(positions, headings, len(self.columns))

    def step(self, state: FloatArray, command: FloatArray, dt: float) -> FloatArray:
        return point_step(
            np.asarray(state, dtype=np.float64), np.asarray(command, dtype=np.float64), dt, self
        )
