"""Set points shared by every vehicle model, eq. (24), (25), (27), and parameter checks.

The raw field vector v = (v_x, v_y[, v_z]) becomes a speed set point v_sp = κ·|v| limited to
20 ft/s (eq. 24) and a heading set point ψ_sp = tan⁻¹(v_y / v_x) (eq. 25, four-quadrant by
default); the heading error is wrapped to (−π, π] (eq. 27). The ``*_eq*`` functions are the
equations for one robot; the array functions below are drivers over them.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from swarmfield import _math as fm
from swarmfield._jit import driver, scalar
from swarmfield.vehicles.base import PI, FloatArray, wrap

#: Below this field magnitude (dimensionless) the command has no direction: keep the heading.
DIRECTION_EPS = 1e-12

HeadingSetpoint = Literal["atan2", "literal"]
HEADING_SETPOINTS: tuple[str, ...] = ("atan2", "literal")


# -- parameter checks ---------------------------------------------------------------------------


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


# -- the equations ------------------------------------------------------------------------------


@scalar
def clip(a, lo, hi):
    """numpy.clip for one value (NaN propagates)."""
    return min(max(a, lo), hi) if a == a else a


@scalar
def command_norm(cx, cy, cz, cap):
    """min(|c|, cap) without overflow for any finite command c.

    The components are clipped to ±cap (which changes the norm only where it already exceeds
    cap) and scaled by 2^−k, 2^k the power of two of cap (|k| ≤ 1000), so that their squares
    cannot overflow: sqrt(x² + y² + z²) of the scaled components, times 2^k. Scaling by a power
    of two is exact, so this is the plain sqrt(x² + y² + z²) to the bit wherever that neither
    overflows nor underflows (cap = 1 scales by 1). One square root, no division and no
    branch: the fused step evaluates it in vectorised loops over robots.
    """
    x = clip(cx, -cap, cap)
    y = clip(cy, -cap, cap)
    z = clip(cz, -cap, cap)
    k = min(max(((fm.float_to_bits(cap) >> 52) & 2047) - 1023, -1000), 1000)
    down = fm.pow2(-k)
    xs = x * down
    ys = y * down
    zs = z * down
    return min(fm.sqrt(xs * xs + ys * ys + zs * zs) * fm.pow2(k), cap)


@scalar
def has_direction(cx, cy, cz):
    """Whether the command has a direction: |c| ≥ DIRECTION_EPS."""
    return command_norm(cx, cy, cz, 1.0) >= DIRECTION_EPS


@scalar
def speed_setpoint_eq24(cx, cy, cz, kappa, max_speed):
    """Eq. (24): v_sp = min(κ·|c|, v_max) (ft/s) for the raw field command c; finite for any
    finite c. κ (ft/s per field unit) and the limit v_max (20 ft/s in the paper)."""
    return min(kappa * command_norm(cx, cy, cz, max_speed / kappa), max_speed)


@scalar
def heading_setpoint_eq25(cx, cy, psi, has, literal):
    """Eq. (25): ψ_sp = tan⁻¹(v_y / v_x) (rad), the current heading ψ where there is no
    direction (``has`` False).

    Four-quadrant (atan2) by default; ``literal`` gives the printed tan⁻¹ in (−π/2, π/2],
    which for v_x < 0 points opposite to the field (folded from atan2, without dividing).
    (Selects, not branches: the fused step evaluates it in vectorised loops over robots.)
    """
    p = fm.atan2(cy, cx)
    folded = fm.select(p > 0.0, p - PI, p + PI)
    p = fm.select((literal != 0) & (cx < 0.0), folded, p)
    return fm.select(has, p, psi)


@scalar
def heading_error_eq27(psi_sp, psi):
    """Eq. (27): the steering demand ψ_sp − ψ, wrapped to (−π, π] (rad)."""
    return wrap(psi_sp - psi)


@scalar
def unit_command(cx, cy, cz):
    """The command's unit vector (0 without a direction), scaled first so it cannot overflow.
    (Selects, not branches: the fused step evaluates it in vectorised loops over robots.)"""
    has = has_direction(cx, cy, cz)
    m = fm.select(has, max(abs(cx), abs(cy), abs(cz)), 1.0)
    sx = cx / m
    sy = cy / m
    sz = cz / m
    n = fm.select(has, fm.sqrt(sx * sx + sy * sy + sz * sz), 1.0)
    return (
        fm.select(has, sx / n, 0.0),
        fm.select(has, sy / n, 0.0),
        fm.select(has, sz / n, 0.0),
        has,
    )


@scalar
def velocity_setpoint_eq24(cx, cy, cz, kappa, max_speed):
    """The velocity set point (ft/s) of a holonomic vehicle: eq. (24)'s speed along the
    command's direction, or κ·c where the command has no direction. Returns (vx, vy, vz, has)."""
    ux, uy, uz, has = unit_command(cx, cy, cz)
    v_sp = speed_setpoint_eq24(cx, cy, cz, kappa, max_speed)
    return (
        fm.select(has, v_sp * ux, kappa * cx),
        fm.select(has, v_sp * uy, kappa * cy),
        fm.select(has, v_sp * uz, kappa * cz),
        has,
    )


# -- array drivers -------------------------------------------------------------------------------


def _command(command: object) -> FloatArray:
    c = np.ascontiguousarray(command, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] not in (2, 3):
        raise ValueError(f"command: expected shape (N, 2) or (N, 3), got {c.shape}")
    return c


@driver
def _setpoint_rows(c, heading, kappa, max_speed, literal, out):
    three = c.shape[1] == 3
    for i in range(c.shape[0]):
        cz = c[i, 2] if three else 0.0
        out[i, 0] = speed_setpoint_eq24(c[i, 0], c[i, 1], cz, kappa, max_speed)
        has = has_direction(c[i, 0], c[i, 1], cz)
        psi_sp = heading_setpoint_eq25(c[i, 0], c[i, 1], heading[i], has, literal)
        out[i, 1] = psi_sp
        out[i, 2] = heading_error_eq27(psi_sp, heading[i])
        out[i, 3] = command_norm(c[i, 0], c[i, 1], cz, max_speed / kappa)
        ux, uy, uz, ok = unit_command(c[i, 0], c[i, 1], cz)
        out[i, 4] = ux
        out[i, 5] = uy
        out[i, 6] = uz
        out[i, 7] = 1.0 if ok else 0.0


def _setpoints(
    command: object, heading: object = None, kappa: float = 1.0, max_speed: float = 1.0,
    mode: str = "atan2",
) -> FloatArray:  # fmt: skip
    c = _command(command)
    h = np.zeros(c.shape[0]) if heading is None else np.ascontiguousarray(heading, float)
    if h.shape != (c.shape[0],):
        raise ValueError(f"heading: expected shape ({c.shape[0]},), got {h.shape}")
    if mode not in HEADING_SETPOINTS:
        raise ValueError(f"mode: must be one of {', '.join(HEADING_SETPOINTS)}; got {mode!r}")
    out = np.empty((c.shape[0], 8))
    _setpoint_rows(c, h, float(kappa), float(max_speed), mode == "literal", out)
    return out


def speed_setpoint(command: FloatArray, kappa: float, max_speed: float) -> FloatArray:
    """Eq. (24) for commands (N, d): v_sp = min(κ·|command|, max_speed) (N,) ft/s."""
    return _setpoints(command, None, kappa, max_speed)[:, 0].copy()


def heading_setpoint(
    command: FloatArray, heading: FloatArray, mode: HeadingSetpoint = "atan2"
) -> FloatArray:
    """Eq. (25) for commands (N, d) and headings (N,) rad: ψ_sp (N,) rad ("atan2" or the
    printed "literal" tan⁻¹); the heading itself where the command has no direction."""
    return _setpoints(command, heading, mode=mode)[:, 1].copy()


def heading_error(command: FloatArray, heading: FloatArray, mode: HeadingSetpoint) -> FloatArray:
    """Eq. (27): wrap(ψ_sp − ψ) in (−π, π] (N,) rad, 0 where the command has no direction."""
    return _setpoints(command, heading, mode=mode)[:, 2].copy()
