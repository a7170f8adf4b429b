"""The attractive point ahead of the swarm, eq. (12)–(14).

    v = S_attract(ρ) · d_attract,    ρ = |p − p_attract|

``shape="unit"`` (default) uses the unit vector toward the point, so S_attract alone sets the
magnitude (≤ 1/2); ``shape="gradient"`` uses eq. (13), f_N·(−2ωΔ), whose magnitude is at most
√(2ω/e) and vanishes a few 1/√ω away (≈ e^(−20) at 20 ft for ω = 0.05: see docs/paper-notes.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarmfield import _math as fm
from swarmfield._jit import driver, record, scalar, table
from swarmfield.fields.limiting import s_attract_eq12
from swarmfield.fields.normal import as_rows, symmetric_gradient_eq8, unit3

FloatArray = NDArray[np.float64]

SHAPE_UNIT, SHAPE_GRADIENT = 0, 1


@dataclass(frozen=True, slots=True)
class AttractionParams:
    """α_attract (1/ft), ω_attract (1/ft²), the vector shape, eq. (7) form and a weight."""

    alpha: float = 20.0
    omega: float = 0.05
    shape: Literal["unit", "gradient"] = "unit"
    normal_literal: bool = False
    gain: float = 1.0

    def __post_init__(self) -> None:
        for name in ("alpha", "omega"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0; got {v!r}")
        if not (math.isfinite(self.gain) and self.gain >= 0):
            raise ValueError(f"gain: must be a finite number >= 0; got {self.gain!r}")
        if self.shape not in ("unit", "gradient"):
            raise ValueError(f"shape: must be one of unit, gradient; got {self.shape!r}")


ATTRACTION_DTYPE = np.dtype(
    [("on", "i8"), ("alpha", "f8"), ("omega", "f8"), ("profile", "i8"), ("literal", "i8"),
     ("gain", "f8")],
    align=True,
)  # fmt: skip


def attraction_record(params: AttractionParams | None, on: bool = True) -> np.record:
    """The :data:`ATTRACTION_DTYPE` record; ``on`` False (or no params) switches it off."""
    r = record(ATTRACTION_DTYPE)
    if params is None:
        return r
    r.on = int(on)
    r.alpha, r.omega, r.gain = params.alpha, params.omega, params.gain
    r.profile = SHAPE_UNIT if params.shape == "unit" else SHAPE_GRADIENT
    r.literal = int(params.normal_literal)
    return r


@scalar
def attraction_eq14(qx, qy, qz, T):
    """Eq. (14) at offset Δ = p − p_attract (ft): gain·S_attract(ρ)·d_attract.

    d_attract is the unit vector toward the point ("unit") or eq. (13), f_N·(−2ωΔ)
    ("gradient"; with the printed, unsquared f_N of eq. (7) when ``T.literal``).
    """
    rho = fm.sqrt(qx * qx + qy * qy + qz * qz)
    if T.profile == SHAPE_UNIT:
        vx, vy, vz = unit3(-qx, -qy, -qz)
    else:
        vx, vy, vz = symmetric_gradient_eq8(qx, qy, qz, T.omega, T.literal)
    w = T.gain * s_attract_eq12(rho, T.alpha)
    return w * vx, w * vy, w * vz


@driver
def _attraction_rows(q, Tt, out):
    T = Tt[0]
    three = q.shape[1] == 3
    for i in range(q.shape[0]):
        qz = q[i, 2] if three else 0.0
        vx, vy, vz = attraction_eq14(q[i, 0], q[i, 1], qz, T)
        out[i, 0] = vx
        out[i, 1] = vy
        if three:
            out[i, 2] = vz


def attraction_distance(positions: ArrayLike, point: ArrayLike) -> FloatArray:
    """Distance (N,) in ft from each robot to the attractive point."""
    q = as_rows(positions, "positions") - np.asarray(point, dtype=np.float64).reshape(1, -1)
    return np.sqrt(np.einsum("nk,nk->n", q, q))


def attraction_field(
    positions: ArrayLike, point: ArrayLike, params: AttractionParams
) -> FloatArray:
    """Eq. (14): S_attract·d_attract toward ``point`` (d,), shape (N, d)."""
    p = as_rows(positions, "positions")
    q = np.ascontiguousarray(p - np.asarray(point, dtype=np.float64).reshape(1, -1))
    out = np.empty_like(q)
    _attraction_rows(q, table(ATTRACTION_DTYPE, [attraction_record(params)]), out)
    return out
