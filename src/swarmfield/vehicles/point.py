"""Holonomic point vehicle.

Barnes et al., Sec. IV: the raw field vector v becomes a speed set point v_sp = κ·|v| limited to
20 ft/s (eq. 24). The point vehicle needs no heading loop: it moves with the scaled field
vector itself, v_sp·v/|v|, so its path is the integral curve of the field (what Sec. III's
plots show). In 3D it moves along the 3D field vector.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np

from swarmfield import _math as fm
from swarmfield._jit import driver, scalar
from swarmfield.vehicles.base import (
    COMMON_COLUMNS,
    POINT,
    FloatArray,
    array_step,
    blank_record,
    rest_state,
    state_columns,
    step_rows,
    wrap,
)
from swarmfield.vehicles.setpoints import check_positive, velocity_setpoint_eq24


@scalar
def point_step_row(row, cx, cy, cz, V):
    """One robot's new full row: v = v_sp·c/|c| (eq. 24; κ·c where c has no direction),
    x ← x + dt·v; heading = the direction of v in the x–y plane (kept when there is none),
    speed = |v|."""
    x, y, z, psi = row[0], row[1], row[2], row[3]
    dt = V.dt
    vx, vy, vz, has = velocity_setpoint_eq24(cx, cy, cz, V.kappa, V.max_speed)
    if has and (vx != 0.0 or vy != 0.0):
        psi = fm.atan2(vy, vx)
    speed = fm.sqrt(vx * vx + vy * vy + vz * vz)
    return (
        x + dt * vx, y + dt * vy, z + dt * vz, wrap(psi), speed,
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    )  # fmt: skip


_here = sys.modules[__name__]


@driver
def _point_rows(x, command, Vt, cmap, out):
    step_rows(_here.point_step_row, x, command, Vt[0], cmap, out)


@dataclass(frozen=True, slots=True)
class PointVehicle:
    """A holonomic point moving with the scaled field vector (no dynamics), 2D or 3D.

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

    def state_columns(self, dim: int) -> tuple[str, ...]:
        return state_columns(self.columns, dim)

    @property
    def max_dt(self) -> float:
        """No internal dynamics: any step is exact for a held command."""
        return float("inf")

    def initial_state(self, positions: FloatArray, headings: FloatArray) -> FloatArray:
        dim = np.asarray(positions).shape[-1]
        return rest_state(positions, headings, self.state_columns(dim))

    def record(self, dt: float, dim: int) -> np.record:
        return blank_record(POINT, dim, dt, self.kappa, self.max_speed)

    def step(self, state: FloatArray, command: FloatArray, dt: float) -> FloatArray:
        return point_step(state, command, dt, self)


def point_step(
    state: FloatArray, command: FloatArray, dt: float, params: PointVehicle
) -> FloatArray:
    """Advance holonomic points by ``dt`` s (exact for a held command).

    ``state`` (N, 4) 2D or (N, 5) 3D: x, y[, z] (ft), heading (rad), speed (ft/s);
    ``command`` (N, d) the raw field vector. Returns the new state.
    """
    return array_step(_point_rows, params, state, command, dt)
