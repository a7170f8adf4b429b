"""What the fused step supports, and a :class:`~swarmfield.engine.Model` as flat arrays.

The fused path covers the corrected default configuration: a 2D formation with gradient
"unit" or "radial", radius "elliptical" or "euclidean", circulate "ccw", "cw" or "none",
limiting on or off with inner "s_in"; avoidance of robots and disc obstacles with shape "unit"
or "gradient", either direction, the squared normal and a finite cut-off (tol > 0); the
attractive point with shape "unit" or "gradient"; a fixed or path reference; the point,
unicycle and RC truck vehicles. :func:`unsupported` names the first thing outside that set
(the engine then falls back to numpy, or refuses with ``backend = "numba"``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from swarmfield import neighbors
from swarmfield.compiled import fields as f
from swarmfield.compiled import motion as mo
from swarmfield.compiled.cells import (
    A_ALPHA,
    A_DIST,
    A_OMEGA,
    A_ON,
    A_RC,
    A_RC2,
    A_S0G0,
    A_SHAPE,
    A_SIGN,
)
from swarmfield.compiled.loop import R_AX, R_AY, R_COS, R_CX, R_CY, R_HEADING, R_SIN
from swarmfield.neighbors import kernel as nk
from swarmfield.reference import FixedReference, PathReference
from swarmfield.vehicles import PointVehicle, RCTruck, UnicycleVehicle
from swarmfield.vehicles.rc_truck import discrete_loop

FloatArray = np.ndarray

_VEHICLES = {PointVehicle: mo.POINT, UnicycleVehicle: mo.UNICYCLE, RCTruck: mo.RC_TRUCK}


def unsupported(model: Any) -> str | None:
    """Why the fused step cannot run ``model`` (a short phrase), or None when it can."""
    fm = model.formation
    if len(fm.widths) != 2:
        return f"a {len(fm.widths)}D formation (the fused step is 2D)"
    if fm.gradient not in ("unit", "radial"):
        return f"formation.gradient = {fm.gradient!r} (supported: 'unit', 'radial')"
    if fm.perp_literal:
        return "formation.perp = 'literal'"
    if fm.n_perp_literal:
        return "formation.n_perp = 'literal'"
    if fm.limiting and fm.inner != "s_in":
        return f"formation.inner = {fm.inner!r} (supported: 's_in')"
    if fm.circulate not in ("ccw", "cw", "none") or fm.radius not in ("elliptical", "euclidean"):
        return f"formation.circulate = {fm.circulate!r}, radius = {fm.radius!r}"
    av = model.avoidance
    if av is not None:
        if av.normal_literal:
            return "avoidance.normal = 'literal'"
        if av.shape not in ("unit", "gradient"):
            return f"avoidance.shape = {av.shape!r}"
        if not av.tol > 0.0:
            return "avoidance.tol = 0 (the exact all-pairs sum has no cut-off)"
    ref = model.reference
    if type(ref) not in (FixedReference, PathReference):
        return f"a reference of type {type(ref).__name__}"
    at = model.attraction
    if at is not None and (type(ref) is PathReference or ref.attract is not None):
        if at.normal_literal:
            return "attraction.normal = 'literal'"
        if at.shape not in ("unit", "gradient"):
            return f"attraction.shape = {at.shape!r}"
    if type(model.vehicle) not in _VEHICLES:
        return f"vehicle {type(model.vehicle).__name__} (supported: point, unicycle, rc_truck)"
    return None


def formation_vector(model: Any) -> FloatArray:
    """F: the formation parameters (indices ``fields.F_*``)."""
    fm = model.formation
    w = np.asarray(fm.widths, dtype=np.float64)
    e = w / w.min()
    out = np.zeros(f.F_SIZE)
    out[f.F_E0], out[f.F_E1] = e
    out[f.F_W0], out[f.F_W1] = w
    out[f.F_DC] = fm.d_c
    out[f.F_AOUT] = fm.alpha_out
    out[f.F_APERP] = fm.alpha_perp
    out[f.F_AIN] = fm.alpha_in
    out[f.F_CIRC] = {"ccw": 1.0, "cw": -1.0, "none": 0.0}[fm.circulate]
    out[f.F_GRAD] = f.GRAD_UNIT if fm.gradient == "unit" else f.GRAD_RADIAL
    out[f.F_RADIUS] = f.RADIUS_EUCLIDEAN if fm.radius == "euclidean" else f.RADIUS_ELLIPTICAL
    out[f.F_LIMIT] = 1.0 if fm.limiting else 0.0
    return out


def avoidance_vector(model: Any, distance: float) -> FloatArray:
    """A: robot–robot and obstacle avoidance (indices ``cells.A_*``, ``fields.A_OBS_*``).

    ``distance`` is the robot–robot avoidance distance D (ft) of this call.
    """
    out = np.zeros(f.A_SIZE)
    av = model.avoidance
    if av is None:
        return out
    code = nk.SHAPES[av.shape]
    sign = 1.0 if av.away else -1.0
    rc = neighbors.cutoff_radius(av.alpha, av.omega, distance, av.shape, av.tol)
    out[A_ON] = 1.0
    out[A_ALPHA] = av.alpha
    out[A_OMEGA] = av.omega
    out[A_DIST] = distance
    out[A_SHAPE] = code
    out[A_SIGN] = sign
    out[A_S0G0] = nk.limiting_scalar(0.0, av.alpha, distance) * nk.shape_scalar(0.0, av.omega, code)
    out[A_RC] = rc
    out[A_RC2] = rc * rc
    out[f.A_OBS_DIST] = av.obstacle_distance
    out[f.A_OBS_SHAPE] = f.SHAPE_UNIT if av.shape == "unit" else f.SHAPE_GRADIENT
    out[f.A_OBS_SIGN] = sign
    return out


def vehicle_vector(model: Any) -> FloatArray:
    """V: the vehicle parameters (indices ``motion.V_*``); Φ, Γ of the truck's speed loop."""
    v = model.vehicle
    out = np.zeros(mo.V_SIZE)
    out[mo.V_CODE] = _VEHICLES[type(v)]
    out[mo.V_KAPPA] = v.kappa
    out[mo.V_VMAX] = v.max_speed
    out[mo.V_DT] = model.dt
    if isinstance(v, UnicycleVehicle):
        out[mo.V_KHEAD] = v.k_heading
        out[mo.V_MAXTURN] = v.max_turn_rate
    if isinstance(v, UnicycleVehicle | RCTruck):
        out[mo.V_LITERAL] = 1.0 if v.heading_setpoint == "literal" else 0.0
    if isinstance(v, RCTruck):
        out[mo.V_WHEELBASE] = v.wheelbase
        out[mo.V_STEER] = v.steer_limit
        phi, gamma = discrete_loop(v, float(model.dt))
        out[mo.V_PHI : mo.V_PHI + 16] = phi.reshape(-1)
        out[mo.V_GAMMA : mo.V_GAMMA + 4] = gamma
    return out


def reference_arrays(model: Any, step: int, n: int) -> tuple[FloatArray, FloatArray]:
    """R (K, 7), one row per step from ``step`` (K = 1 for a fixed reference), and T.

    Each row holds the centre, the frame heading with its cosine and sine (numpy's, as
    :func:`swarmfield.fields.formation.rotation` computes them) and the attractive point.
    """
    ref = model.reference
    steps = [step] if type(ref) is FixedReference else range(step, step + n)
    rows = np.zeros((len(steps), 7))
    attract = False
    for j, s in enumerate(steps):
        r = ref.at(s * model.dt)
        h = float(r.heading)
        rows[j, R_CX], rows[j, R_CY] = r.center[0], r.center[1]
        rows[j, R_HEADING] = h
        rows[j, R_COS], rows[j, R_SIN] = np.cos(h), np.sin(h)
        if r.attract is not None:
            attract = True
            rows[j, R_AX], rows[j, R_AY] = r.attract[0], r.attract[1]
    t = np.zeros(f.T_SIZE)
    at = model.attraction
    if at is not None and attract:
        t[f.T_ON] = 1.0
        t[f.T_ALPHA] = at.alpha
        t[f.T_OMEGA] = at.omega
        t[f.T_SHAPE] = f.SHAPE_UNIT if at.shape == "unit" else f.SHAPE_GRADIENT
        t[f.T_GAIN] = at.gain
    return rows, t


def avoidance_distance(model: Any, n_alive: int) -> float:
    """D (ft) as the numpy engine uses it, NaN without avoidance."""
    return math.nan if model.avoidance is None else float(model.avoidance_distance(n_alive))
