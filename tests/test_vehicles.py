"""Vehicle models: analytic solutions, the oracle's steps and the continuous truck model of
eq. (17)–(23), (26)–(27) (tests/oracles.py, integrated by a stiff solver), limits, properties.

The UAV has its own file (test_uav.py).
"""

from __future__ import annotations

import contextlib
import warnings

import numpy as np
import oracles as O
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.testing import assert_allclose, assert_array_equal
from scipy.integrate import solve_ivp

from swarmfield.vehicles import (
    COMMON_COLUMNS,
    VEHICLES,
    PointVehicle,
    RCTruck,
    UAVehicle,
    UnicycleVehicle,
    Vehicle,
    make_vehicle,
    vehicle_parameters,
)
from swarmfield.vehicles.rc_truck import discrete_loop, loop_matrices
from swarmfield.vehicles.setpoints import heading_error, heading_setpoint, speed_setpoint

pytestmark = pytest.mark.kernel

DT = 0.01
ALL = (PointVehicle(), UnicycleVehicle(), RCTruck(), UAVehicle())
GROUND = (PointVehicle(), UnicycleVehicle(), RCTruck())
DEG30 = np.deg2rad(30.0)


@contextlib.contextmanager
def strict():
    """Turn warnings and numpy overflow, division by zero and invalid results into errors."""
    with warnings.catch_warnings(), np.errstate(divide="raise", over="raise", invalid="raise"):
        warnings.simplefilter("error")
        yield


def run(vehicle, state, command, steps, dt=DT):
    for _ in range(steps):
        state = vehicle.step(state, command, dt)
    return state


def heading_cmd(angle, magnitude=1.0):
    """A (1, 2) field command of the given direction (rad) and magnitude."""
    return magnitude * np.array([[np.cos(angle), np.sin(angle)]])


def at_rest(vehicle, n=1, heading=0.0):
    return vehicle.initial_state(np.zeros((n, 2)), np.full(n, heading))


# --- set points, eq. (24)-(25) -----------------------------------------------------------


def test_speed_setpoint_scales_and_saturates():
    c = np.array([[0.3, 0.4], [3.0, 4.0], [1e12, -1e12], [1e300, 1e300], [0.0, 0.0]])
    assert_allclose(speed_setpoint(c, 10.0, 20.0), [5.0, 20.0, 20.0, 20.0, 0.0])


def test_literal_heading_differs_from_atan2_only_for_negative_vx():
    c = np.array([[1.0, 1.0], [1.0, -2.0], [-1.0, 1.0], [-1.0, -2.0], [0.0, 3.0], [0.0, -3.0]])
    psi = np.zeros(len(c))
    a = heading_setpoint(c, psi, "atan2")
    with strict():
        lit = heading_setpoint(c, psi, "literal")
    assert_allclose(lit[:2], a[:2])
    assert_allclose(np.abs(lit[2:4] - a[2:4]), np.pi)  # points opposite to the field
    assert_allclose(lit[:4], np.arctan(c[:4, 1] / c[:4, 0]))
    assert_allclose(lit[4:], [np.pi / 2, -np.pi / 2])


def test_no_direction_keeps_heading():
    c = np.array([[0.0, 0.0], [1e-13, -1e-13]])
    psi = np.array([0.7, -2.0])
    for mode in ("atan2", "literal"):
        assert_array_equal(heading_setpoint(c, psi, mode), psi)


# --- point ------------------------------------------------------------------------------


def test_point_straight_line_and_saturation():
    v = PointVehicle()
    s0 = v.initial_state(np.array([[1.0, 2.0], [0.0, 0.0]]), np.zeros(2))
    c = np.array([[0.1, 0.05], [30.0, 40.0]])
    s = run(v, s0, c, 100)
    assert_allclose(s[0, :2], [1.0 + 1.0 * 1.0, 2.0 + 0.5 * 1.0], rtol=1e-12)
    assert_allclose(s[1, :2], [12.0, 16.0], rtol=1e-12)  # |v| clipped to 20 ft/s
    assert_allclose(s[:, 3], [np.hypot(1.0, 0.5), 20.0])
    assert_allclose(s[:, 2], np.arctan2(c[:, 1], c[:, 0]))
    s2 = v.step(s, np.zeros((2, 2)), DT)
    assert_array_equal(s2[:, :3], s[:, :3])  # zero command: stop, keep heading
    assert_array_equal(s2[:, 3], 0.0)


# --- unicycle ---------------------------------------------------------------------------


def test_unicycle_circle_at_saturated_turn_rate():
    v = UnicycleVehicle()
    # Set point at (almost) -π from heading 0: error ≈ -π + 3t stays beyond -0.6 rad until
    # t ≈ 0.85 s, so ω = -3 rad/s the whole time and the path is a circle of radius v/3.
    c = heading_cmd(-np.pi + 1e-9, 1.5)  # v = 15 ft/s
    t = 0.8
    s = run(v, at_rest(v), c, 80)
    w, speed = -3.0, 15.0
    x = speed / w * np.sin(w * t)
    y = speed / w * (1.0 - np.cos(w * t))
    assert_allclose(s[0, :3], [x, y, w * t], atol=1e-12)
    assert_allclose(s[0, 3:], [speed, w])


def test_unicycle_straight_line_and_heading_convergence():
    v = UnicycleVehicle()
    s = run(v, at_rest(v), heading_cmd(0.0, 1.0), 50)
    assert_allclose(s[0, :3], [5.0, 0.0, 0.0], atol=1e-12)
    s = run(v, at_rest(v), heading_cmd(0.5, 1.0), 300)
    assert abs(s[0, 2] - 0.5) < 1e-6  # error × 0.95 per step


def test_arc_displacement_is_the_integral_of_eq_21_23():
    from swarmfield.vehicles.unicycle import arc_displacement

    rng = np.random.default_rng(6)
    psi, dist, dpsi = rng.uniform(-4, 4, 50), rng.uniform(-3, 3, 50), rng.uniform(-2, 2, 50)
    dpsi[:3] = 0.0  # straight
    dx, dy = arc_displacement(psi, dist, dpsi)
    for k in range(50):  # ∫ (cos ψ(s), sin ψ(s)) ds with ψ linear in s, by quadrature
        s = np.linspace(0.0, 1.0, 2001)
        ang = psi[k] + dpsi[k] * s
        assert dx[k] == pytest.approx(dist[k] * np.trapezoid(np.cos(ang), s), abs=1e-6)
        assert dy[k] == pytest.approx(dist[k] * np.trapezoid(np.sin(ang), s), abs=1e-6)
    x2, y2 = arc_displacement(psi.reshape(5, 10), 2.0, 0.0)  # broadcasting
    assert x2.shape == (5, 10)
    assert_allclose(x2, 2.0 * np.cos(psi.reshape(5, 10)), rtol=1e-12)


def test_unicycle_arc_is_exact_for_any_step():
    v = UnicycleVehicle(k_heading=1.0, max_turn_rate=0.1)  # error ≥ 0.9 rad: ω = 0.1 held
    s_many = run(v, at_rest(v), heading_cmd(1.0), 100, dt=0.01)
    s_one = run(v, at_rest(v), heading_cmd(1.0), 1, dt=1.0)
    assert_allclose(s_many[0, :3], s_one[0, :3], rtol=1e-9)


@pytest.mark.parametrize("vehicle", [UnicycleVehicle(), RCTruck()])
def test_heading_error_turns_the_short_way_across_pi(vehicle):
    s = at_rest(vehicle, heading=np.pi - 0.1)
    s = vehicle.step(s, heading_cmd(-np.pi + 0.1), DT)
    s = vehicle.step(s, heading_cmd(-np.pi + 0.1), DT)
    turn = s[0, 4] if vehicle.name == "unicycle" else s[0, 6]
    assert turn > 0.0  # +0.2 rad, not -2π + 0.2
    assert -np.pi < s[0, 2] <= np.pi


def test_literal_setpoint_drives_opposite_for_negative_vx():
    c = np.array([[-1.0, 0.0]])
    atan = run(UnicycleVehicle(), at_rest(UnicycleVehicle()), c, 400)
    lit_v = UnicycleVehicle(heading_setpoint="literal")
    lit = run(lit_v, at_rest(lit_v), c, 400)
    assert atan[0, 0] < -20.0  # turns around and follows the field
    assert_allclose(lit[0, :3], [40.0, 0.0, 0.0])  # tan⁻¹(0/−1) = 0: drives away from it


# --- RC truck: the speed loop -----------------------------------------------------------

#: The paper's constants (Sec. IV): N_mw, K_t (N·m/A), W (lb), r_w (ft); g = 32.2 ft/s².
N_MW, K_T, WEIGHT, R_W, G = 28.91, 0.000162, 14.875, 0.3, 32.2
#: 1 N·m in lbf·ft from the exact definitions 1 lbf = 4.4482216152605 N, 1 ft = 0.3048 m.
NM_IN_LBFT = 1.0 / (4.4482216152605 * 0.3048)


def test_truck_force_gain_from_the_paper_constants():
    """Eq. (17) with (20): dv/dt = N_mw·K_t·i (N·m → lbf·ft) / ((W/g)·r_w), in ft/s² per A."""
    gain = N_MW * K_T * NM_IN_LBFT / ((WEIGHT / G) * R_W)
    assert gain == pytest.approx(0.024925, abs=1e-6)  # 28.91·1.62e-4·0.73756 / (0.46196·0.3)
    p = RCTruck()
    a, _ = loop_matrices(p)
    assert a[2, 0] == pytest.approx(gain, rel=1e-9)
    # The continuous model accelerates by exactly that per ampere (v = v_sp: no voltage).
    x = np.array([1.0, 0.0, 5.0, 0.0, 0.0, 0.0])
    assert O.truck_rhs(0.0, x, 5.0, 0.0, p)[2] == pytest.approx(gain, rel=1e-9)
    # And the discrete step: from rest with current i0 and no command, v after a short step
    # is gain·∫i dt, ∫i dt ≈ i0·dt for dt far below the electrical time constant L/R.
    dt = 1e-9
    s = p.initial_state(np.zeros((1, 2)), np.zeros(1))
    s[0, 4] = 1000.0  # A
    s = p.step(s, np.zeros((1, 2)), dt)
    assert s[0, 3] == pytest.approx(gain * 1000.0 * dt, rel=1e-3)


def test_truck_loop_dc_gain_equals_continuous():
    p = RCTruck()
    a, b = loop_matrices(p)
    ad, bd = discrete_loop(p, DT)
    dc_cont = -np.linalg.solve(a[:3, :3], b[:3])
    dc_disc = np.linalg.solve(np.eye(3) - ad[:3, :3], bd[:3])
    assert_allclose(dc_cont, [0.0, 0.0, 1.0], atol=1e-12)
    assert_allclose(dc_disc, dc_cont, atol=1e-9)


def test_truck_open_loop_poles_match_errata():
    a, _ = loop_matrices(RCTruck())  # the motor block (i, w_m) does not depend on kp
    poles = np.sort(np.linalg.eigvals(a[:2, :2]).real)
    assert_allclose(poles, [-2573.0, -27.2], rtol=2e-3)


@pytest.mark.parametrize("kp", [1.0, 10.0, 50.0])
@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_truck_loop_matches_stiff_solver(kp, dt):
    p = RCTruck(kp=kp)
    a, b = loop_matrices(p)
    z0, v_sp = np.array([100.0, 30.0, 5.0, 0.0]), 12.0
    sol = solve_ivp(
        lambda t, z: a @ z + b * v_sp,
        (0, dt),
        z0,
        "LSODA",
        rtol=1e-10,
        atol=1e-12,
        jac=lambda t, z: a,
    )
    ad, bd = discrete_loop(p, dt)
    got, ref = ad @ z0 + bd * v_sp, sol.y[:, -1]
    # The current ends as a small residue of a transient of ~1e5 A: scale by each peak.
    peak = np.max(np.abs(sol.y), axis=1)
    assert np.all(np.abs(got - ref) <= 1e-8 * np.abs(ref) + 1e-10 * peak)


def test_truck_step_matches_continuous_model_at_saturated_steering():
    p = RCTruck()
    v_sp, psi_sp = 10.0, np.deg2rad(170.0)  # error stays > 30°: α = 30° throughout
    x0 = np.array([0.0, 0.0, 0.0, 1.0, 2.0, 0.0])
    sol = solve_ivp(O.truck_rhs, (0, 0.1), x0, "LSODA", args=(v_sp, psi_sp, p), rtol=1e-10,
                    atol=1e-12)  # fmt: skip
    ref = sol.y[:, -1]
    s = p.initial_state(np.array([[1.0, 2.0]]), np.zeros(1))
    s = run(p, s, heading_cmd(psi_sp, v_sp / p.kappa), 10)
    assert_allclose(s[0, [4, 5, 3, 0, 1, 2]], ref, rtol=1e-7, atol=1e-8)
    assert_allclose(s[0, 6], DEG30)


def test_truck_step_converges_to_continuous_model_as_dt_shrinks():
    p = RCTruck()
    x0 = np.array([0.0, 0.0, 8.0, 0.0, 0.0, 0.0])
    u = (8.0, 0.2)  # unsaturated steering: the held α_s is first-order accurate
    ref = solve_ivp(O.truck_rhs, (0, 0.2), x0, "LSODA", args=(*u, p), rtol=1e-10,
                    atol=1e-12).y[:, -1]  # fmt: skip
    errs = []
    for n in (20, 40, 80):
        s = np.array([[0.0, 0.0, 0.0, 8.0, 0.0, 0.0, 0.0]])
        s = run(p, s, heading_cmd(0.2, 0.8), n, dt=0.2 / n)
        errs.append(np.hypot(*(s[0, :2] - ref[3:5])))
    assert errs[0] < 1e-2 and errs[2] < errs[1] < errs[0]
    assert_allclose(errs[0] / errs[1], 2.0, rtol=0.25)  # first order


def test_truck_semigroup_one_long_step_equals_many():
    p = RCTruck()
    s0 = at_rest(p)
    c = heading_cmd(0.0, 1.0)
    assert_allclose(run(p, s0, c, 100)[0, :6], run(p, s0, c, 1, dt=1.0)[0, :6], rtol=1e-9)


def test_truck_speed_converges_to_setpoint():
    p = RCTruck()
    s = run(p, at_rest(p), heading_cmd(0.0, 1.0), 1, dt=120.0)
    assert_allclose(s[0, 3], 10.0, rtol=1e-9)
    assert abs(s[0, 4]) < 1e-6 and abs(s[0, 5]) < 1e-6  # i → 0, w_m → 0


@pytest.mark.parametrize("kp", [1.0, 2.0, 5.0, 10.0, 20.0, 50.0])
def test_truck_stable_at_10ms_for_kp_range(kp):
    p = RCTruck(kp=kp)
    ad, _ = discrete_loop(p, DT)
    assert np.max(np.abs(np.linalg.eigvals(ad[:3, :3]))) < 1.0
    s = run(p, at_rest(p), heading_cmd(0.0, 1.0), 2000)
    assert np.all(np.isfinite(s)) and abs(s[0, 3] - 10.0) < 0.02 * 10.0


def test_explicit_euler_blows_up_at_10ms():
    """Evidence for the exact discretisation: forward Euler on eq. (17)-(20), (26)."""
    p = RCTruck()
    a, b = loop_matrices(p)
    assert np.max(np.abs(np.linalg.eigvals(np.eye(3) + DT * a[:3, :3]))) > 10.0
    z = np.zeros(3)
    with np.errstate(all="ignore"):
        for _ in range(20):
            z = z + DT * (a[:3, :3] @ z + b[:3] * 10.0)
    assert not np.all(np.abs(z) < 1e6)


def test_truck_default_kp_never_overshoots_but_kp20_does():
    """0 → 20 ft/s sampled every 0.1 ms: kp = 10 stays below 20 ft/s; kp = 20 peaks ≈ 21.9."""
    peaks = {}
    for kp in (10.0, 20.0):
        p = RCTruck(kp=kp)
        s, vmax = at_rest(p), 0.0
        for _ in range(200):
            s = p.step(s, heading_cmd(0.0, 1e12), 1e-4)
            vmax = max(vmax, s[0, 3])
        peaks[kp] = vmax
    assert peaks[10.0] <= 20.0 and peaks[20.0] > 21.0


def test_truck_speed_limit_for_huge_commands():
    p = RCTruck()
    s = run(p, at_rest(p), heading_cmd(0.3, 1e12), 3000)
    assert s[0, 3] <= 20.0 and s[0, 3] > 19.9
    s = run(p, s, heading_cmd(0.3, 1e12), 1, dt=200.0)
    assert_allclose(s[0, 3], 20.0, rtol=1e-9)


def test_truck_response_numbers_in_docs():
    """The step-response figures quoted in docs/vehicles.md (kp = 10, dt = 10 ms), against the
    continuous model of eq. (17)–(20), (26) integrated by a stiff solver."""
    p = RCTruck()
    s = run(p, at_rest(p), heading_cmd(0.0, 1.0), 1)
    assert s[0, 3] > 9.0  # 90 % and 95 % within the first step
    s = run(p, s, heading_cmd(0.0, 1.0), 9)
    sol = solve_ivp(O.truck_rhs, (0, 0.1), np.zeros(6), "LSODA", args=(10.0, 0.0, p),
                    rtol=1e-11, atol=1e-12)  # fmt: skip
    assert_allclose(s[0, 3], sol.y[2, -1], rtol=1e-8)
    assert_allclose(s[0, 3] / 10.0, 0.9735, atol=5e-4)  # at 0.1 s


@pytest.mark.parametrize(
    "vehicle",
    [
        PointVehicle(),
        UnicycleVehicle(),
        RCTruck(),
        UnicycleVehicle(heading_setpoint="literal", k_heading=8.0),
        RCTruck(heading_setpoint="literal", kp=3.0),
    ],
    ids=lambda v: f"{v.name}-{getattr(v, 'heading_setpoint', '')}",
)
def test_step_equals_the_oracle(vehicle):
    """One step of each model from random states under random commands (including no
    direction and saturating ones) against the oracle's step."""
    rng = np.random.default_rng(8)
    n = 12
    cols = vehicle.columns
    s = vehicle.initial_state(rng.normal(0, 10, (n, 2)), rng.uniform(-np.pi, np.pi, n))
    s[:, 3] = rng.uniform(0, 15, n)  # moving
    if vehicle.name == "rc_truck":
        s[:, 4] = rng.normal(0, 50, n)  # current, A
        s[:, 5] = rng.normal(0, 20, n)  # omega_m
    c = rng.normal(0, 1, (n, 2))
    c[0] = 0.0
    c[1] = [1e-13, 0.0]  # no direction
    c[2] *= 1e6  # saturating
    c[3] = [-0.5, 0.2]  # v_x < 0: where the printed tan⁻¹ differs
    got = vehicle.step(s, c, DT)
    for i in range(n):
        row = dict(zip(cols, s[i], strict=True))
        want = O.VEHICLE_STEPS[vehicle.name](row, O.vec(c[i]), DT, vehicle)
        w = np.array([want[k] for k in cols])
        scale = np.maximum(np.abs(w), 1.0)
        # closed forms to rounding; the truck against LSODA (rtol 1e-12) through a transient
        # of thousands of amperes: 1e-8 of each value
        rtol = 1e-8 if vehicle.name == "rc_truck" else 1e-12
        assert np.all(np.abs(got[i] - w) <= rtol * scale), (i, got[i], w)


def test_heading_error_is_wrapped_the_short_way():
    rng = np.random.default_rng(2)
    c = rng.normal(0, 1, (200, 2))
    psi = rng.uniform(-10, 10, 200)
    for mode in ("atan2", "literal"):
        e = heading_error(c, psi, mode)
        want = [O.wrap(O.heading_setpoint_eq25(O.vec(ci), p, mode == "literal") - p)
                for ci, p in zip(c, psi, strict=True)]  # fmt: skip
        assert_allclose(e, want, atol=1e-12)
        assert np.all((e > -np.pi) & (e <= np.pi))


# --- RC truck: steering and kinematics --------------------------------------------------


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_truck_steering_saturates_at_30_degrees(sign):
    p = RCTruck()
    s = p.step(at_rest(p), heading_cmd(sign * 2.0), DT)
    assert_allclose(s[0, 6], sign * DEG30)
    s = p.step(at_rest(p), heading_cmd(sign * 0.2), DT)
    assert_allclose(s[0, 6], sign * 0.2)


def test_truck_minimum_turning_radius():
    p = RCTruck()
    s = at_rest(p)
    pts = []
    for k in range(400):  # command always 90° left of the heading: steering stays at +30°
        s = p.step(s, heading_cmd(s[0, 2] + np.pi / 2, 0.5), DT)
        if k >= 200:
            pts.append(s[0, :2])
    pts = np.array(pts)
    # Least-squares circle: x² + y² = 2ax + 2by + c.
    m = np.column_stack([2 * pts, np.ones(len(pts))])
    (a, b, c), *_ = np.linalg.lstsq(m, (pts**2).sum(axis=1), rcond=None)
    radius = np.sqrt(c + a * a + b * b)
    assert_allclose(radius, 0.5 / np.tan(DEG30), rtol=1e-9)
    assert_allclose(radius, 0.866, atol=1e-3)


# --- all models -------------------------------------------------------------------------


@pytest.mark.parametrize("vehicle", ALL, ids=lambda v: v.name)
def test_vectorised_step_equals_per_robot_step(vehicle):
    rng = np.random.default_rng(3)
    n = 16
    s = vehicle.initial_state(rng.normal(0, 10, (n, 2)), rng.uniform(-4, 4, n))
    for _ in range(3):
        c = rng.normal(0, 1, (n, 2))
        c[0] = 0.0
        c[1] *= 1e12
        s = vehicle.step(s, c, DT)
        alone = np.vstack([vehicle.step(s[i : i + 1], c[i : i + 1], DT) for i in range(n)])
        assert_allclose(vehicle.step(s, c, DT), alone, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("vehicle", ALL, ids=lambda v: v.name)
def test_zero_and_huge_commands_are_finite_without_warnings(vehicle):
    c = np.array([[0.0, 0.0], [1e12, 1e12], [-1e12, 0.0], [0.0, -1e12], [1e300, -1e300]])
    s = at_rest(vehicle, len(c))
    with strict():
        s = run(vehicle, s, c, 100)
    assert np.all(np.isfinite(s))
    assert np.all(s[:, 3] <= 20.0 + 1e-9)


def bounded(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def states_and_commands(draw, vehicle):
    n = draw(st.integers(1, 6))
    k = len(vehicle.columns)
    scale = np.array([1e6, 1e6, 1e3, 30.0, 1e5, 1e4, 3.0])[:k]
    unit = draw(arrays(np.float64, (n, k), elements=bounded(-1.0, 1.0)))
    mag = draw(st.sampled_from([0.0, 1e-14, 1.0, 1e12, 1e300]))
    cmd = draw(arrays(np.float64, (n, 2), elements=bounded(-1.0, 1.0))) * mag
    dt = draw(bounded(1e-4, 0.05))
    return unit * scale, cmd, dt


@pytest.mark.parametrize("vehicle", ALL, ids=lambda v: v.name)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_property_finite_same_shape_and_inputs_untouched(vehicle, data):
    state, cmd, dt = data.draw(states_and_commands(vehicle))
    state0, cmd0 = state.copy(), cmd.copy()
    with strict():
        out = vehicle.step(state, cmd, dt)
    assert out.shape == state.shape and out.dtype == np.float64
    assert np.all(np.isfinite(out))
    assert np.all((out[:, 2] > -np.pi) & (out[:, 2] <= np.pi))
    assert_array_equal(state, state0)
    assert_array_equal(cmd, cmd0)


# --- protocol, registry, validation -----------------------------------------------------


@pytest.mark.parametrize("vehicle", ALL, ids=lambda v: v.name)
def test_protocol_and_initial_state(vehicle):
    assert isinstance(vehicle, Vehicle)
    assert vehicle.columns[:4] == COMMON_COLUMNS
    assert VEHICLES[vehicle.name] is type(vehicle)
    s = vehicle.initial_state(np.array([[1.0, 2.0]]), np.array([3 * np.pi]))
    assert s.shape == (1, len(vehicle.columns))
    assert_allclose(s[0, :3], [1.0, 2.0, np.pi])
    assert_array_equal(s[0, 3:], 0.0)
    assert vehicle.max_dt > 0


def test_max_dt_values():
    assert PointVehicle().max_dt == np.inf
    assert_allclose(UnicycleVehicle().max_dt, 0.1)
    assert_allclose(RCTruck().max_dt, 0.0125)


def test_make_vehicle():
    assert make_vehicle("rc_truck", kp=20.0) == RCTruck(kp=20.0)
    assert "kp" in vehicle_parameters("rc_truck") and "name" not in vehicle_parameters("point")
    with pytest.raises(ValueError, match=r"unknown vehicle 'car'; allowed: point, unicycle, rc_"):
        make_vehicle("car")
    with pytest.raises(ValueError, match=r"'k_p' \(did you mean 'kp'\?\)"):
        make_vehicle("rc_truck", k_p=3.0)
    with pytest.raises(ValueError, match="'name'"):
        make_vehicle("point", name="x")


@pytest.mark.parametrize(
    ("cls", "kwargs", "match"),
    [
        (PointVehicle, {"kappa": -1.0}, r"PointVehicle\.kappa: must be a finite number > 0"),
        (UnicycleVehicle, {"max_turn_rate": np.inf}, r"max_turn_rate: must be a finite"),
        (UnicycleVehicle, {"heading_setpoint": "atan"}, r"one of atan2, literal"),
        (RCTruck, {"kp": 0.0}, r"RCTruck\.kp: must be a finite number > 0"),
        (RCTruck, {"steer_limit": 2.0}, r"RCTruck\.steer_limit: must be in \(0, π/2\)"),
        (RCTruck, {"wheelbase": True}, r"RCTruck\.wheelbase"),
    ],
)
def test_parameter_validation(cls, kwargs, match):
    with pytest.raises(ValueError, match=match):
        cls(**kwargs)


def test_step_rejects_bad_shapes_and_dt():
    v = UnicycleVehicle()
    s = at_rest(v, 2)
    with pytest.raises(ValueError, match="command"):
        v.step(s, np.zeros((3, 2)), DT)
    with pytest.raises(ValueError, match="state"):
        v.step(s[:, :4], np.zeros((2, 2)), DT)
    with pytest.raises(ValueError, match="dt"):
        v.step(s, np.zeros((2, 2)), 0.0)


def test_discretisation_is_cached_and_read_only():
    p = RCTruck()
    ad, bd = discrete_loop(p, DT)
    assert discrete_loop(RCTruck(), DT)[0] is ad
    assert not ad.flags.writeable and not bd.flags.writeable


def test_the_command_norm_is_the_plain_norm_to_the_bit_and_cannot_overflow():
    """Eq. (24)'s |c| is sqrt(x² + y²) of the command to the bit (the norm scales the
    components by a power of two of its cap, which is exact, and has no division), and stays
    finite where the plain squares overflow (a cap beyond 1e150: κ tiny)."""
    rng = np.random.default_rng(3)
    c = rng.normal(size=(2000, 2)) * 10.0 ** rng.uniform(-6, 6, size=(2000, 1))
    for kappa in (0.7, 3.0, 1e-3):
        v = speed_setpoint(c, kappa, 1e9)  # unsaturated: κ·|c|
        np.testing.assert_array_equal(v, kappa * np.sqrt(c[:, 0] ** 2 + c[:, 1] ** 2))
    huge = np.array([[1e200, -1e200], [3e199, 4e199], [-1e-300, 0.0]])
    v = speed_setpoint(huge, 1e-200, 20.0)  # cap 2e201: the plain squares overflow
    assert_allclose(v, 1e-200 * np.hypot(huge[:, 0], huge[:, 1]), rtol=4e-16, atol=0)
