"""Set points and checks shared by every vehicle model, eq. (24), (25), (27).

The raw field vector (v_x, v_y) becomes a speed set point v_sp = κ·|v| limited to 20 ft/s
(eq. 24) and a heading set point ψ_sp = tan⁻¹(v_y / v_x) (eq. 25, four-quadrant by default);
the heading error is wrapped to (−π, π] (eq. 27).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from .base import HEADING, FloatArray, X, Y, wrap_angle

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
