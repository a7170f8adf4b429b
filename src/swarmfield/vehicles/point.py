"""Holonomic point vehicle, and the set-point functions every model shares.

Barnes et al., Sec. IV: the raw field vector (v_x, v_y) becomes a speed set point
v_sp = κ·|v| limited to 20 ft/s (eq. 24) and a heading set point ψ_sp = tan⁻¹(v_y / v_x)
(eq. 25). The point vehicle needs no heading loop: it moves with the scaled field vector
itself, so its path is the integral curve of the field (what Sec. III's plots show).

The set-point functions live here, in the simplest model, and the other models import them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from .base import COMMON_COLUMNS, HEADING, SPEED, FloatArray, X, Y, wrap_angle

#: Below this field magnitude (dimensionless) the command has no direction: keep the heading.
DIRECTION_EPS = 1e-12

HeadingSetpoint = Literal["atan2", "literal"]
HEADING_SETPOINTS: tuple[str, ...] = ("atan2", "literal")


def check_param(owner: str, name: str, value: object, allowed: str, ok: bool) -> None:
    """Raise ``ValueError("owner.name: must be allowed; got value")`` unless ``ok``."""
    if not ok:
        raise ValueError(f"{owner}.{name}: must be {allowed}; got {value!r}")


def is_real(value: object) -> bool:
    """True for a finite int or float that is not a bool."""
    return isinstance(value, int | float) and not isinstance(value, bool) and np.isfinite(value)


def check_positive(owner: str, name: str, value: object) -> None:
    """Require a finite real number > 0."""
    check_param(owner, name, value, "a finite number > 0", is_real(value) and value > 0)


def check_state(state: FloatArray, command: FloatArray, n_columns: int, dt: float) -> None:
    """Validate the shapes of ``state`` (N, k) and ``command`` (N, 2) and the step ``dt`` > 0."""
    if state.ndim != 2 or state.shape[1] != n_columns:
        raise ValueError(f"state: expected shape (N, {n_columns}), got {state.shape}")
    if command.shape != (state.shape[0], 2):
        raise ValueError(f"command: expected shape ({state.shape[0]}, 2), got {command.shape}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: must be a finite number > 0; got {dt!r}")


def command_norm(command: FloatArray, cap: float) -> FloatArray:
    """``min(|command|, cap)`` (N,) without overflow for any finite command (N, 2).

    Clipping each component to ±cap first changes the norm only where it already exceeds cap.
    """
    c = np.clip(command, -cap, cap)
    return np.minimum(np.hypot(c[:, 0], c[:, 1]), cap)


def command_direction(command: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unit vector of each command (N, 2) and whether it has a direction (N,) bool.

    A command with ``|command| < DIRECTION_EPS`` has no direction; its unit vector is 0.
    """
    m = np.max(np.abs(command), axis=1)
    has = command_norm(command, 1.0) >= DIRECTION_EPS
    scaled = command / np.where(has, m, 1.0)[:, None]  # components in [-1, 1], max is 1
    n = np.hypot(scaled[:, 0], scaled[:, 1])  # in [1, √2] where has
    unit = np.where(has[:, None], scaled / np.where(has, n, 1.0)[:, None], 0.0)
    return unit, has


def speed_setpoint(command: FloatArray, kappa: float, max_speed: float) -> FloatArray:
    """Speed set point, eq. (24).

    Parameters
    ----------
    command : (N, 2) float
        Raw field vector (v_x, v_y), dimensionless.
    kappa : float
        Scale factor κ (ft/s per field unit).
    max_speed : float
        Limit (ft/s); the paper uses 20 ft/s.

    Returns
    -------
    (N,) float
        v_sp = min(κ·|command|, max_speed) in ft/s; finite for any finite command.
    """
    return np.minimum(kappa * command_norm(command, max_speed / kappa), max_speed)


def heading_setpoint(
    command: FloatArray, heading: FloatArray, mode: HeadingSetpoint = "atan2"
) -> FloatArray:
    """Heading set point, eq. (25).

    Parameters
    ----------
    command : (N, 2) float
        Raw field vector (v_x, v_y), dimensionless.
    heading : (N,) float
        Current heading ψ (rad), returned where the command has no direction.
    mode : {"atan2", "literal"}
        ``"atan2"``: the four-quadrant angle of the command. ``"literal"``: tan⁻¹(v_y/v_x)
        as printed, in (−π/2, π/2]; for v_x < 0 it points opposite to the field (the
        printed form loses the quadrant). v_x = 0 gives ±π/2, with no division.

    Returns
    -------
    (N,) float
        ψ_sp (rad).
    """
    psi = np.arctan2(command[:, 1], command[:, 0])
    if mode == "literal":
        # arctan(v_y / v_x) folded from atan2 without dividing (no overflow, no 0/0).
        folded = np.where(psi > 0.0, psi - np.pi, psi + np.pi)
        psi = np.where(command[:, 0] < 0.0, folded, psi)
    _, has = command_direction(command)
    return np.where(has, psi, heading)


def heading_error(command: FloatArray, heading: FloatArray, mode: HeadingSetpoint) -> FloatArray:
    """wrap(ψ_sp − ψ) in (−π, π] (rad), 0 where the command has no direction (eq. 27)."""
    return wrap_angle(heading_setpoint(command, heading, mode) - heading)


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


def rest_state(positions: FloatArray, headings: FloatArray, n_columns: int) -> FloatArray:
    """State block (N, n_columns): x, y, wrapped heading, and zeros in the other columns."""
    positions = np.asarray(positions, dtype=np.float64)
    headings = np.asarray(headings, dtype=np.float64)
    if positions.ndim != 2 or positions.shape[1] != 2:
        raise ValueError(f"positions: expected shape (N, 2), got {positions.shape}")
    if headings.shape != (positions.shape[0],):
        raise ValueError(f"headings: expected shape ({positions.shape[0]},), got {headings.shape}")
    out = np.zeros((positions.shape[0], n_columns), dtype=np.float64)
    out[:, X : Y + 1] = positions
    out[:, HEADING] = wrap_angle(headings)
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
