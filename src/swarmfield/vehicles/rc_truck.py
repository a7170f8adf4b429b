"""RC truck with Ackermann steering, Barnes et al. Sec. IV, eq. (17)–(27).

Speed loop: a P controller V = K_p·(v_sp − v) (eq. 26) drives a DC motor (eq. 18–20) whose
torque accelerates the truck (eq. 17). For v_sp held over a step this chain is linear and
time-invariant, and it is stiff (open-loop poles ≈ −2573 and −27 s⁻¹), so it is discretised
exactly with a matrix exponential (:func:`discrete_loop`) instead of integrated. Steering
(eq. 27) is the wrapped heading error clipped to ±30°, held over the step; with constant
steering the bicycle kinematics (eq. 21–23) trace an exact arc whatever the speed profile
within the step. A ground vehicle: 2D only.

Units: ft, s, rad, lb (weight), slug (mass); the motor constants are SI (Ω, H, N·m/A,
N·m·s, rad/(V·s), kg·m²) and its torque is converted to lb·ft, as in the paper.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field, fields
from functools import lru_cache

import numpy as np
from scipy.linalg import expm

from swarmfield import _math as fm
from swarmfield._jit import driver, scalar
from swarmfield.vehicles.base import (
    COMMON_COLUMNS,
    RC_TRUCK,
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
from swarmfield.vehicles.unicycle import arc_eq21_23

#: N·m → lb·ft.
NM_TO_LBFT = 0.737562149
#: Gravity (ft/s²) used by the paper to turn weight into mass.
GRAVITY = 32.2


def force_gain(params: RCTruck) -> float:
    """dv/dt per ampere (ft/s² / A): N_mw·K_t·0.737562 / ((W/32.2)·r_w), eq. (17) with (20)."""
    mass = params.weight / GRAVITY
    return params.gear_ratio * params.torque_constant * NM_TO_LBFT / (mass * params.wheel_radius)


def loop_matrices(params: RCTruck) -> tuple[FloatArray, FloatArray]:
    """The closed speed loop dz/dt = A·z + B·v_sp, eq. (17)–(20) with (26).

    z = (i [A], w_m [rad/s], v [ft/s], s [ft]), s = ∫v dt the distance travelled:

        di/dt   = −(R/L) i − w_m/(K_v L) + V/L,   V = K_p (v_sp − v)    eq. (18), (26)
        dw_m/dt = (K_t/J) i − (b/J) w_m                                   eq. (19)
        dv/dt   = N_mw T_m / ((W/32.2) r_w),      T_m = K_t i (lb·ft)     eq. (17), (20)
        ds/dt   = v

    Returns A (4, 4) and B (4,).
    """
    r_l = params.resistance / params.inductance
    emf = 1.0 / (params.voltage_constant * params.inductance)
    a = np.zeros((4, 4))
    a[0] = (-r_l, -emf, -params.kp / params.inductance, 0.0)  # eq. (18) with V of eq. (26)
    a[1, :2] = (params.torque_constant / params.inertia, -params.damping / params.inertia)  # (19)
    a[2, 0] = force_gain(params)  # eq. (17), (20)
    a[3, 2] = 1.0  # ds/dt = v
    b = np.array([params.kp / params.inductance, 0.0, 0.0, 0.0])
    return a, b


@lru_cache(maxsize=64)
def discrete_loop(params: RCTruck, dt: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretisation of :func:`loop_matrices` over ``dt`` s (cached).

    ``expm([[A, B], [0, 0]]·dt) = [[Φ, Γ], [0, 1]]`` so that z(t+dt) = Φ z(t) + Γ v_sp for v_sp
    held over the step. The returned arrays are read-only.
    """
    a, b = loop_matrices(params)
    m = np.zeros((5, 5))
    m[:4, :4] = a
    m[:4, 4] = b
    e = expm(m * dt)
    ad, bd = e[:4, :4].copy(), e[:4, 4].copy()
    ad.setflags(write=False)
    bd.setflags(write=False)
    return ad, bd


@scalar
def steer_angle_eq27(psi_sp, psi, steer_limit):
    """Eq. (27) with the Ackermann limit: α_s = clip(wrap(ψ_sp − ψ), ±limit) (rad)."""
    return clip(heading_error_eq27(psi_sp, psi), -steer_limit, steer_limit)


@scalar
def truck_step_row(row, cx, cy, cz, V):
    """One truck's new full row.

    α_s = clip(e, ±limit) (eq. 27, e = wrap(ψ_sp − ψ) of eq. 25); the speed loop
    z ← Φ z + Γ v_sp (eq. 17–20, 26, exact for v_sp of eq. 24 held), s = z_3 the distance
    driven; Δψ = s·sin α_s / d_w (eq. 23) and the ground distance s·cos α_s along the exact
    arc (eq. 21–22). State columns used: x, y, heading, speed (= v), current, omega_m, steer.
    """
    x, y, psi = row[0], row[1], row[3]
    v, cur, w = row[4], row[6], row[7]
    v_sp = speed_setpoint_eq24(cx, cy, 0.0, V.kappa, V.max_speed)
    has = has_direction(cx, cy, 0.0)
    alpha = steer_angle_eq27(heading_setpoint_eq25(cx, cy, psi, has, V.literal), psi,
                             V.steer_limit)  # fmt: skip
    p = V.phi
    g = V.gamma
    z0 = cur * p[0] + w * p[1] + v * p[2] + v_sp * g[0]
    z1 = cur * p[4] + w * p[5] + v * p[6] + v_sp * g[1]
    z2 = cur * p[8] + w * p[9] + v * p[10] + v_sp * g[2]
    s = cur * p[12] + w * p[13] + v * p[14] + v_sp * g[3]
    dpsi = s * fm.sin(alpha) / V.wheelbase
    dx, dy = arc_eq21_23(psi, s * fm.cos(alpha), dpsi)
    return (
        x + dx, y + dy, 0.0, wrap(psi + dpsi), z2, 0.0, z0, z1, alpha,
        0.0, 0.0, 0.0,
    )  # fmt: skip


_here = sys.modules[__name__]


@driver
def _truck_rows(x, command, Vt, cmap, out):
    step_rows(_here.truck_step_row, x, command, Vt[0], cmap, out)


@dataclass(frozen=True, slots=True)
class RCTruck:
    """The paper's RC truck; defaults are its constants (Sec. IV).

    Parameters
    ----------
    kappa : float
        κ of eq. (24), ft/s per field unit.
    max_speed : float
        Speed-set-point limit (ft/s).
    kp : float
        Speed-loop gain K_p of eq. (26), volts per ft/s. Not given in the paper; 10 is the
        largest round gain whose step response never overshoots the set point (see
        docs/vehicles.md).
    gear_ratio, wheel_radius, weight : float
        N_mw (-), r_w (ft), W (lb) of eq. (17).
    resistance, inductance, torque_constant, damping, voltage_constant, inertia : float
        R (Ω), L (H), K_t (N·m/A), b (N·m·s), K_v (rad/(V·s)), J (kg·m²) of eq. (18)–(20).
    wheelbase : float
        d_w (ft) of eq. (23).
    steer_limit : float
        Steering limit (rad), ±30° in the paper.
    heading_setpoint : {"atan2", "literal"}
        Form of eq. (25); see :func:`swarmfield.vehicles.setpoints.heading_setpoint_eq25`.
    """

    kappa: float = 10.0
    max_speed: float = 20.0
    kp: float = 10.0
    gear_ratio: float = 28.91
    wheel_radius: float = 0.3
    weight: float = 14.875
    resistance: float = 0.26e-3
    inductance: float = 0.1e-6
    torque_constant: float = 0.000162
    damping: float = 0.0005
    voltage_constant: float = 11.67
    inertia: float = 0.002
    wheelbase: float = 0.5
    steer_limit: float = float(np.deg2rad(30.0))
    heading_setpoint: HeadingSetpoint = "atan2"
    name: str = field(default="rc_truck", init=False, repr=False)

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name not in ("name", "heading_setpoint", "steer_limit"):
                check_positive("RCTruck", f.name, getattr(self, f.name))
        lim = self.steer_limit
        check_positive("RCTruck", "steer_limit", lim)
        check_param("RCTruck", "steer_limit", lim, "in (0, π/2) rad", lim < np.pi / 2)
        check_param(
            "RCTruck",
            "heading_setpoint",
            self.heading_setpoint,
            "one of " + ", ".join(HEADING_SETPOINTS),
            self.heading_setpoint in HEADING_SETPOINTS,
        )

    @property
    def columns(self) -> tuple[str, ...]:
        return (*COMMON_COLUMNS, "current", "omega_m", "steer")

    def state_columns(self, dim: int) -> tuple[str, ...]:
        if dim != 2:
            raise ValueError("vehicle 'rc_truck' is a ground vehicle: dim must be 2")
        return self.columns

    @property
    def max_dt(self) -> float:
        """0.5·d_w / max_speed (0.0125 s by default).

        The speed loop is exact for any step. Steering is held over a step, so a small
        heading error maps to e·(1 − v·dt/d_w): at top speed the step must stay below
        d_w/v (0.025 s) to avoid overshoot and below 2·d_w/v (0.05 s) to avoid a limit
        cycle; 0.5·d_w/v halves the error per step.
        """
        return 0.5 * self.wheelbase / self.max_speed

    def initial_state(self, positions: FloatArray, headings: FloatArray) -> FloatArray:
        return rest_state(positions, headings, self.state_columns(np.asarray(positions).shape[-1]))

    def record(self, dt: float, dim: int) -> np.record:
        r = blank_record(RC_TRUCK, dim, dt, self.kappa, self.max_speed)
        r.literal = int(self.heading_setpoint == "literal")
        r.wheelbase, r.steer_limit = self.wheelbase, self.steer_limit
        phi, gamma = discrete_loop(self, float(dt))
        r.phi[:] = phi.reshape(-1)
        r.gamma[:] = gamma
        return r

    def step(self, state: FloatArray, command: FloatArray, dt: float) -> FloatArray:
        return truck_step(state, command, dt, self)


def truck_step(state: FloatArray, command: FloatArray, dt: float, params: RCTruck) -> FloatArray:
    """Advance trucks by ``dt`` s: exact speed loop, exact arc at held steering.

    ``state`` (N, 7): x, y (ft), heading (rad), speed v (ft/s, body frame, eq. 17), current
    (A), omega_m (rad/s), steer (rad); ``command`` (N, 2) the raw field vector (v_sp of eq. 24
    ≥ 0: the truck only drives forward; ψ_sp of eq. 25). Returns the new state; heading
    wrapped to (−π, π], steer the α_s used over the step.
    """
    return array_step(_truck_rows, params, state, command, dt, dim=2)


def steer_angle(psi_sp: FloatArray, psi: FloatArray, steer_limit: float) -> FloatArray:
    """α_s = clip(wrap(ψ_sp − ψ), ±limit) (rad) for arrays (:func:`steer_angle_eq27`)."""
    a, b = np.broadcast_arrays(np.asarray(psi_sp, float), np.asarray(psi, float))
    out = np.empty(a.shape)
    _steer_rows(np.ascontiguousarray(a).reshape(-1), np.ascontiguousarray(b).reshape(-1),
                float(steer_limit), out.reshape(-1))  # fmt: skip
    return out


@driver
def _steer_rows(psi_sp, psi, limit, out):
    for i in range(psi.size):
        out[i] = steer_angle_eq27(psi_sp[i], psi[i], limit)
