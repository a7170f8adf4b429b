"""RC truck with Ackermann steering, Barnes et al. Sec. IV, eq. (17)–(27).

Speed loop: a P controller V = K_p·(v_sp − v) (eq. 26) drives a DC motor (eq. 18–20) whose
torque accelerates the truck (eq. 17). For v_sp held over a step this chain is linear and
time-invariant, and it is stiff (open-loop poles ≈ −2573 and −27 s⁻¹), so it is discretised
exactly with a matrix exponential instead of integrated. Steering (eq. 27) is the wrapped
heading error clipped to ±30°, held over the step; with constant steering the bicycle
kinematics (eq. 21–23) trace an exact arc whatever the speed profile within the step.

Units: ft, s, rad, lb (weight), slug (mass); the motor constants are SI (Ω, H, N·m/A,
N·m·s, rad/(V·s), kg·m²) and its torque is converted to lb·ft, as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from functools import lru_cache

import numpy as np
from scipy.linalg import expm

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
from .unicycle import arc_displacement

#: N·m → lb·ft.
NM_TO_LBFT = 0.737562149
#: Gravity (ft/s²) used by the paper to turn weight into mass.
GRAVITY = 32.2
CURRENT, OMEGA_M, STEER = 4, 5, 6


def force_gain(params: RCTruck) -> float:
    """dv/dt per ampere (ft/s² / A): N_mw·K_t·0.737562 / ((W/32.2)·r_w), eq. (17) with (20)."""
    mass = params.weight / GRAVITY
    return params.gear_ratio * params.torque_constant * NM_TO_LBFT / (mass * params.wheel_radius)


def loop_matrices(params: RCTruck) -> tuple[FloatArray, FloatArray]:
    """Continuous closed speed loop dz/dt = A·z + B·v_sp, eq. (17)–(20), (26).

    Parameters
    ----------
    params : RCTruck

    Returns
    -------
    A : (4, 4) float
        For z = (i [A], w_m [rad/s], v [ft/s], s [ft]) with s = ∫v dt the distance travelled.
    B : (4,) float
        Input vector for the speed set point v_sp (ft/s).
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

    ``expm([[A, B], [0, 0]]·dt) = [[A_d, B_d], [0, 1]]`` so that z(t+dt) = A_d z(t) + B_d v_sp
    for v_sp held over the step. The returned arrays are read-only.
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


def steer_angle(psi_sp: FloatArray, psi: FloatArray, steer_limit: float) -> FloatArray:
    """α_s = clip(wrap(ψ_sp − ψ), ±limit) (rad), eq. (27) with the ±30° Ackermann limit."""
    return np.clip(wrap_angle(psi_sp - psi), -steer_limit, steer_limit)


def deriv(t: float, x: FloatArray, u: tuple[float, float], params: RCTruck) -> FloatArray:
    """Continuous-time truck model, eq. (17)–(23), (26)–(27), for stiff ODE solvers.

    Parameters
    ----------
    t : float
        Time (s); unused (the model is time-invariant).
    x : (6,) float
        (i [A], w_m [rad/s], v [ft/s], X [ft], Y [ft], ψ [rad]).
    u : (v_sp, ψ_sp)
        Speed set point (ft/s) and heading set point (rad), i.e. after eq. (24)–(25).
    params : RCTruck

    Returns
    -------
    (6,) float
        dx/dt.
    """
    i, w, v, _, _, psi = x
    v_sp, psi_sp = u
    volts = params.kp * (v_sp - v)  # eq. (26)
    di = (
        -params.resistance / params.inductance * i
        - w / (params.voltage_constant * params.inductance)
        + volts / params.inductance
    )  # eq. (18)
    dw = (params.torque_constant * i - params.damping * w) / params.inertia  # eq. (19)
    dv = force_gain(params) * i  # eq. (17), (20)
    alpha = steer_angle(np.float64(psi_sp), np.float64(psi), params.steer_limit)
    ground = v * np.cos(alpha)
    return np.array(
        [
            di,
            dw,
            dv,
            ground * np.cos(psi),
            ground * np.sin(psi),
            v * np.sin(alpha) / params.wheelbase,
        ]
    )  # eq. (21)–(23)


def truck_step(state: FloatArray, command: FloatArray, dt: float, params: RCTruck) -> FloatArray:
    """Advance trucks by ``dt`` s: exact speed loop, exact arc at held steering.

    Parameters
    ----------
    state : (N, 7) float
        Columns x, y (ft), heading (rad), speed v (ft/s, body frame, eq. 17), current (A),
        omega_m (rad/s), steer (rad).
    command : (N, 2) float
        Raw field vector, dimensionless; v_sp (eq. 24, ≥ 0: the truck only drives forward)
        and ψ_sp (eq. 25) are held over the step.
    dt : float
        Step (s).
    params : RCTruck

    Returns
    -------
    (N, 7) float
        New state. With s = ∫v dt over the step (exact), Δψ = s·sin α_s / d_w and the ground
        distance is ℓ = s·cos α_s, displaced by ℓ·sinc(Δψ/2) along ψ + Δψ/2 (eq. 21–23).
        Heading is wrapped to (−π, π]; steer is the α_s used over the step.
    """
    check_state(state, command, len(params.columns), dt)
    psi = state[:, HEADING]
    v_sp = speed_setpoint(command, params.kappa, params.max_speed)
    alpha = np.clip(
        heading_error(command, psi, params.heading_setpoint),
        -params.steer_limit,
        params.steer_limit,
    )
    ad, bd = discrete_loop(params, float(dt))
    i, w, v = state[:, CURRENT], state[:, OMEGA_M], state[:, SPEED]
    # Elementwise rather than a matmul: each robot's result is independent of N, bit for bit.
    z = i[:, None] * ad[:, 0] + w[:, None] * ad[:, 1] + v[:, None] * ad[:, 2] + v_sp[:, None] * bd
    s = z[:, 3]
    dpsi = s * np.sin(alpha) / params.wheelbase
    dx, dy = arc_displacement(psi, s * np.cos(alpha), dpsi)
    out = np.empty_like(state, dtype=np.float64)
    out[:, X] = state[:, X] + dx
    out[:, Y] = state[:, Y] + dy
    out[:, HEADING] = wrap_angle(psi + dpsi)
    out[:, SPEED] = z[:, 2]
    out[:, CURRENT] = z[:, 0]
    out[:, OMEGA_M] = z[:, 1]
    out[:, STEER] = alpha
    return out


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
        Form of eq. (25); see :func:`swarmfield.vehicles.point.heading_setpoint`.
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
        return rest_state(positions, headings, len(self.columns))

    def step(self, state: FloatArray, command: FloatArray, dt: float) -> FloatArray:
        return truck_step(
            np.asarray(state, dtype=np.float64), np.asarray(command, dtype=np.float64), dt, self
        )
