"""UAV: a point mass with limited speed, acceleration and climb rate, 2D or 3D.

The paper's future work extends the method "to unmanned aerial vehicles (UAVs) by making the
formation function a trivariate normal". The vehicle is the simplest model that flies like
one: the field command c (3D) sets a velocity set point along c with the speed of eq. (24),
v_sp = min(κ|c|, v_max), its vertical part clipped to ±``max_climb_rate``; the velocity then
moves toward the set point with an acceleration of at most ``max_accel`` (reaching it within
the step when it can), and the position integrates that velocity exactly (constant
acceleration over the step). Heading is the direction of the horizontal velocity (kept while
hovering), speed its 3D magnitude.

State columns: x, y[, z] (ft), heading (rad), speed (ft/s), vx, vy[, vz] (ft/s).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np

from swarmfield import _math as fm
from swarmfield._jit import driver, scalar
from swarmfield.vehicles.base import (
    COMMON_COLUMNS,
    UAV,
    FloatArray,
    array_step,
    blank_record,
    rest_state,
    step_rows,
    wrap,
)
from swarmfield.vehicles.setpoints import check_positive, clip, velocity_setpoint_eq24


@scalar
def uav_step_row(row, cx, cy, cz, V):
    """One UAV's new full row (see the module docstring)."""
    x, y, z, psi = row[0], row[1], row[2], row[3]
    vx, vy, vz = row[9], row[10], row[11]
    dt = V.dt
    wx, wy, wz, _ = velocity_setpoint_eq24(cx, cy, cz, V.kappa, V.max_speed)
    wz = clip(wz, -V.max_climb_rate, V.max_climb_rate)
    dx, dy, dz = wx - vx, wy - vy, wz - vz
    n = fm.sqrt(dx * dx + dy * dy + dz * dz)
    reach = V.max_accel * dt
    if n > reach:
        k = reach / n
        dx, dy, dz = dx * k, dy * k, dz * k
    nx, ny, nz = vx + dx, vy + dy, vz + dz
    if nx != 0.0 or ny != 0.0:
        psi = fm.atan2(ny, nx)
    return (
        x + dt * (0.5 * (vx + nx)),
        y + dt * (0.5 * (vy + ny)),
        z + dt * (0.5 * (vz + nz)),
        wrap(psi),
        fm.sqrt(nx * nx + ny * ny + nz * nz),
        0.0, 0.0, 0.0, 0.0,
        nx, ny, nz,
    )  # fmt: skip


_here = sys.modules[__name__]


@driver
def _uav_rows(x, command, Vt, cmap, out):
    step_rows(_here.uav_step_row, x, command, Vt[0], cmap, out)


@dataclass(frozen=True, slots=True)
class UAVehicle:
    """A point-mass UAV (2D or 3D).

    Parameters
    ----------
    kappa : float
        κ of eq. (24), ft/s per field unit.
    max_speed : float
        Speed limit (ft/s).
    max_accel : float
        Acceleration limit (ft/s²).
    max_climb_rate : float
        Vertical speed limit (ft/s).
    """

    kappa: float = 10.0
    max_speed: float = 20.0
    max_accel: float = 30.0
    max_climb_rate: float = 10.0
    name: str = field(default="uav", init=False, repr=False)

    def __post_init__(self) -> None:
        for f in ("kappa", "max_speed", "max_accel", "max_climb_rate"):
            check_positive("UAVehicle", f, getattr(self, f))

    @property
    def columns(self) -> tuple[str, ...]:
        return (*COMMON_COLUMNS, "vx", "vy")

    def state_columns(self, dim: int) -> tuple[str, ...]:
        if dim == 3:
            return ("x", "y", "z", "heading", "speed", "vx", "vy", "vz")
        return self.columns

    @property
    def max_dt(self) -> float:
        """Any step: the motion is exact for the acceleration held over the step."""
        return float("inf")

    def initial_state(self, positions: FloatArray, headings: FloatArray) -> FloatArray:
        return rest_state(positions, headings, self.state_columns(np.asarray(positions).shape[-1]))

    def record(self, dt: float, dim: int) -> np.record:
        r = blank_record(UAV, dim, dt, self.kappa, self.max_speed)
        r.max_accel, r.max_climb_rate = self.max_accel, self.max_climb_rate
        return r

    def step(self, state: FloatArray, command: FloatArray, dt: float) -> FloatArray:
        return uav_step(state, command, dt, self)


def uav_step(state: FloatArray, command: FloatArray, dt: float, params: UAVehicle) -> FloatArray:
    """Advance UAVs by ``dt`` s; ``state`` (N, 6) in 2D or (N, 8) in 3D, ``command`` (N, d)."""
    return array_step(_uav_rows, params, state, command, dt)
