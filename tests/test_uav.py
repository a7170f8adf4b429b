"""The UAV vehicle: a point mass with limited speed, acceleration and climb rate (2D and 3D),
against the oracle's step and closed forms; its limits hold for any command, alone and in a
compiled 3D run."""

from __future__ import annotations

import math

import numpy as np
import oracles as O
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from numpy.testing import assert_allclose

from swarmfield.simulation import Simulation
from swarmfield.vehicles import UAVehicle, make_vehicle

pytestmark = pytest.mark.kernel

DT = 0.01
UAV = UAVehicle(kappa=10.0, max_speed=20.0, max_accel=30.0, max_climb_rate=10.0)


def rest(dim, n=1, heading=0.0, v=UAV):
    return v.initial_state(np.zeros((n, dim)), np.full(n, heading))


def run(v, s, c, steps, dt=DT):
    for _ in range(steps):
        s = v.step(s, c, dt)
    return s


def velocity(s, dim):
    """Columns vx, vy[, vz] of a UAV state block."""
    return s[:, -dim:]


@pytest.mark.parametrize("dim", [2, 3])
def test_step_equals_the_oracle(dim):
    rng = np.random.default_rng(1)
    n = 30
    v = UAVehicle(kappa=8.0, max_speed=15.0, max_accel=12.0, max_climb_rate=3.0)
    cols = v.state_columns(dim)
    s = v.initial_state(rng.normal(0, 20, (n, dim)), rng.uniform(-np.pi, np.pi, n))
    s[:, -dim:] = rng.normal(0, 6, (n, dim))
    c = rng.normal(0, 1, (n, dim))
    c[0] = 0.0
    c[1] = 1e-13  # no direction: κ·c
    c[2] *= 1e8  # saturating
    if dim == 3:
        c[3] = [0.0, 0.0, 5.0]  # straight up: the climb rate binds
    got = v.step(s, c, DT)
    for i in range(n):
        want = O.uav_step(dict(zip(cols, s[i], strict=True)), O.vec(c[i]), DT, v)
        assert_allclose(got[i], [want[k] for k in cols], rtol=1e-12, atol=1e-12)


def test_acceleration_from_rest_closed_form():
    """A held horizontal command of size 1.5 (v_sp = 15 ft/s): v = a·t until 0.5 s, then 15 ft/s;
    the distance after 1 s is ½·30·0.5² + 15·0.5 = 11.25 ft, along the command."""
    th = 0.7
    c = 1.5 * np.array([[math.cos(th), math.sin(th), 0.0]])
    s = run(UAV, rest(3), c, 100)
    assert_allclose(s[0, :3], 11.25 * np.array([math.cos(th), math.sin(th), 0.0]), rtol=1e-12,
                    atol=1e-12)  # fmt: skip
    assert_allclose(velocity(s, 3)[0], 15.0 * c[0] / 1.5, rtol=1e-12, atol=1e-12)
    assert s[0, 3] == pytest.approx(th) and s[0, 4] == pytest.approx(15.0)
    half = run(UAV, rest(3), c, 25)  # still accelerating: v = 7.5, x = ½·30·0.25²
    assert half[0, 4] == pytest.approx(7.5, rel=1e-12)
    assert np.linalg.norm(half[0, :3]) == pytest.approx(0.9375, rel=1e-12)


def test_climb_rate_is_clipped_without_slowing_the_horizontal_motion():
    c = np.array([[0.6, 0.0, 1.0]])  # v_sp = 20·(0.6, 0, 1)/1.17: vertical 17.1 > 10
    s = run(UAV, rest(3), c, 200)
    speed_sp = min(10.0 * math.hypot(0.6, 1.0), 20.0)
    vx = speed_sp * 0.6 / math.hypot(0.6, 1.0)
    assert_allclose(velocity(s, 3)[0], [vx, 0.0, 10.0], rtol=1e-12)
    down = run(UAV, rest(3), np.array([[0.0, 0.0, -100.0]]), 200)
    assert_allclose(velocity(down, 3)[0], [0.0, 0.0, -10.0], atol=1e-12)


def test_heading_follows_the_horizontal_velocity_and_is_kept_while_hovering():
    s = run(UAV, rest(3, heading=1.0), np.array([[0.0, 0.0, 0.5]]), 10)
    assert s[0, 3] == 1.0  # climbing straight up: no horizontal velocity, heading kept
    s = run(UAV, s, np.array([[-1.0, -1.0, 0.0]]), 100)
    assert s[0, 3] == pytest.approx(-3 * math.pi / 4)
    hover = run(UAV, s, np.zeros((1, 3)), 200)  # decelerates to a stop, heading kept
    assert_allclose(velocity(hover, 3), 0.0, atol=1e-12)
    assert hover[0, 3] == pytest.approx(-3 * math.pi / 4)


@settings(max_examples=80, deadline=None)
@given(
    dim=st.sampled_from([2, 3]),
    v0=arrays(np.float64, 3, elements=st.floats(-1.0, 1.0)),
    c=arrays(np.float64, 3, elements=st.floats(-1.0, 1.0)),
    mag=st.sampled_from([0.0, 1e-13, 0.1, 1.0, 1e6, 1e300]),
    dt=st.floats(1e-4, 0.5),
)
def test_limits_hold_for_any_command(dim, v0, c, mag, dt):
    v = UAVehicle(kappa=10.0, max_speed=12.0, max_accel=7.0, max_climb_rate=2.0)
    s = rest(dim, v=v)
    start = v0[:dim] * np.array([7.0, 7.0, 2.0])[:dim]  # within the limits
    s[:, -dim:] = start
    out = v.step(s, (c[:dim] * mag)[None, :], dt)
    new = velocity(out, dim)[0]
    assert np.all(np.isfinite(out))
    assert np.linalg.norm(new) <= 12.0 * (1 + 1e-12)
    assert np.linalg.norm(new - start) <= 7.0 * dt * (1 + 1e-12)
    if dim == 3:
        assert abs(new[2]) <= 2.0 * (1 + 1e-12)
    assert out[0, -dim - 1] == pytest.approx(np.linalg.norm(new))  # speed = |v|
    assert -math.pi < out[0, dim] <= math.pi


def test_limits_hold_in_a_compiled_3d_run():
    """uav-shell-3d stepped by the fused step: every step's speed, acceleration and climb
    rate within the vehicle's limits, and each limit reached (so the check bites)."""
    sim = Simulation("uav-shell-3d", overrides=["vehicle.max_accel=15.0",
                                                 "vehicle.max_climb_rate=3.0"])  # fmt: skip
    V = sim.model.vehicle
    cols = list(sim.model.columns)
    vel = [cols.index(k) for k in ("vx", "vy", "vz")]
    before = sim.state.x[:, vel].copy()
    peak = {"speed": 0.0, "accel": 0.0, "climb": 0.0}
    for _ in range(150):
        sim.step(1)
        now = sim.state.x[:, vel]
        peak["speed"] = max(peak["speed"], np.linalg.norm(now, axis=1).max())
        peak["accel"] = max(
            peak["accel"], np.linalg.norm(now - before, axis=1).max() / sim.model.dt
        )
        peak["climb"] = max(peak["climb"], np.abs(now[:, 2]).max())
        before = now.copy()
    assert peak["speed"] <= V.max_speed * (1 + 1e-12)
    assert peak["accel"] <= V.max_accel * (1 + 1e-9)
    assert peak["climb"] <= V.max_climb_rate * (1 + 1e-12)
    assert peak["accel"] > 0.99 * V.max_accel and peak["climb"] > 0.99 * V.max_climb_rate


def test_columns_initial_state_and_parameters():
    v = make_vehicle("uav", max_accel=5.0)
    assert v == UAVehicle(max_accel=5.0)
    assert v.state_columns(2) == ("x", "y", "heading", "speed", "vx", "vy")
    assert v.state_columns(3) == ("x", "y", "z", "heading", "speed", "vx", "vy", "vz")
    s = v.initial_state(np.array([[1.0, 2.0, 3.0]]), np.array([3 * math.pi]))
    assert_allclose(s[0], [1.0, 2.0, 3.0, math.pi, 0, 0, 0, 0])
    assert v.max_dt == math.inf
    for name in ("kappa", "max_speed", "max_accel", "max_climb_rate"):
        with pytest.raises(ValueError, match=rf"UAVehicle\.{name}: must be a finite number > 0"):
            UAVehicle(**{name: 0.0})
    with pytest.raises(ValueError, match="state"):
        v.step(rest(2, v=v), np.zeros((1, 3)), DT)  # a 2D state with a 3D command
