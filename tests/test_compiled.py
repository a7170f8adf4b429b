"""The compiled fused step against the numpy reference engine, and its determinism."""

from __future__ import annotations

import math
from dataclasses import replace

import numba
import numpy as np
import pytest

from swarmfield import compiled, engine, neighbors
from swarmfield.compiled import loop, threaded
from swarmfield.simulation import Simulation

BASE = {"duration": 10.0, "seed": 3}

CONFIGS = {
    "paper-circle": "paper-circle",
    "point-cw-radial-ellipse-obstacles": {
        **BASE,
        "swarm": {"count": 60, "vehicle": "point", "spawn": {"radius": 25.0}},
        "formation": {
            "alpha": 3.0,
            "beta": 1.5,
            "circulate": "cw",
            "gradient": "radial",
            "radius": "euclidean",
            "orientation": 0.4,
        },
        "avoidance": {"shape": "gradient"},
        "obstacles": [
            {"center": [3.0, 4.0], "radius": 1.0},
            {"center": [-8.0, 0.0], "radius": 2.0},
        ],
    },
    "unicycle-none-nolimit-literal-toward": {
        **BASE,
        "swarm": {"count": 30, "vehicle": "unicycle", "spawn": {"radius": 20.0}},
        "vehicle": {"heading_setpoint": "literal"},
        "formation": {"circulate": "none", "limiting": False},
        "avoidance": {"direction": "toward", "obstacle_distance": 3.0},
        "obstacles": [{"center": [0.0, 0.0], "radius": 2.0}],
        "attraction": {"point": [30.0, 5.0], "shape": "gradient"},
    },
    "truck-path-ellipse": {
        **BASE,
        "swarm": {"count": 30, "vehicle": "rc_truck", "spawn": {"radius": 15.0}},
        "formation": {"alpha": 3.0, "beta": 1.0},
        "path": {"waypoints": [[0.0, 0.0], [60.0, 20.0], [60.0, 80.0]], "speed": 5.0},
    },
    "point-auto-distance": {
        **BASE,
        "swarm": {"count": 40, "vehicle": "point", "spawn": {"kind": "ring", "radius": 12.0}},
        "avoidance": {"distance": "auto"},
    },
    "truck-no-avoidance-attract": {
        **BASE,
        "swarm": {"count": 20, "vehicle": "rc_truck"},
        "avoidance": {"enabled": False},
        "attraction": {"point": [-20.0, 10.0]},
    },
}


def models(scenario, overrides=()):
    """The fused and the numpy model of one scenario, and its first state."""
    sim = Simulation(scenario, overrides=list(overrides))
    fused = replace(sim.model, backend="numba")
    return fused, replace(sim.model, backend="numpy"), sim.state


def numpy_run(model, state, n):
    out = [state]
    for _ in range(n):
        state, _ = engine.step(model, state)
        out.append(state)
    return out


def close(a, b, scale=1.0):
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * scale)


@pytest.mark.parametrize("name", list(CONFIGS))
def test_fused_step_equals_numpy_step_along_a_trajectory(name):
    fused, ref, s0 = models(CONFIGS[name])
    assert compiled.unsupported(fused) is None
    states = numpy_run(ref, s0, 60)
    for s in states[::6]:
        a, da = engine.step(fused, s)
        b, db = engine.step(ref, s)
        assert a.step == b.step == s.step + 1
        close(a.x, b.x, scale=np.abs(b.x).max())
        np.testing.assert_allclose(da.nearest, db.nearest, rtol=1e-12)
        np.testing.assert_allclose(da.clearance, db.clearance, rtol=1e-12, atol=1e-12)
        assert da.distance == db.distance or (math.isnan(da.distance) and math.isnan(db.distance))


@pytest.mark.parametrize("name", list(CONFIGS))
def test_fused_trajectory_stays_with_numpy(name):
    fused, ref, s0 = models(CONFIGS[name])
    n = 150
    a, da = engine.advance(fused, s0, n)
    b = numpy_run(ref, s0, n)
    _, db = engine.step(ref, b[-2])
    assert a.step == b[-1].step == n
    close(a.x, b[-1].x, scale=np.abs(b[-1].x).max())
    np.testing.assert_allclose(da.nearest, db.nearest, rtol=1e-9)


def test_lost_robots_are_frozen_and_excluded():
    fused, ref, s0 = models(CONFIGS["point-cw-radial-ellipse-obstacles"])
    alive = s0.alive.copy()
    alive[[2, 11, 30]] = False
    s0 = replace(s0, alive=alive)
    a, da = engine.advance(fused, s0, 40)
    b = numpy_run(ref, s0, 40)
    _, db = engine.step(ref, b[-2])
    np.testing.assert_array_equal(a.x[~alive], s0.x[~alive])
    close(a.x, b[-1].x, scale=100.0)
    assert np.all(np.isinf(da.nearest[~alive]))
    np.testing.assert_allclose(da.clearance, db.clearance, rtol=1e-9)


def test_hashed_layout_and_coincident_robots():
    """A robot 10⁷ ft away forces the hashed cell table; two robots share a position."""
    pos = [[0.0, 0.0], [0.0, 0.0], [1e7, 0.0]] + [[3.0 * k, 2.0 * (k % 3)] for k in range(1, 30)]
    sc = {**BASE, "swarm": {"vehicle": "point", "positions": pos}}
    fused, ref, s0 = models(sc)
    a, da = engine.step(fused, s0)
    b, db = engine.step(ref, s0)
    close(a.x, b.x, scale=1e7)
    np.testing.assert_array_equal(da.nearest[:2], 0.0)
    np.testing.assert_allclose(da.nearest, db.nearest, rtol=1e-12)
    assert not np.array_equal(a.x[0], a.x[1])  # the coincident pair is pushed apart


def test_many_robots_threaded_equals_numpy():
    n = compiled.PARALLEL_MIN + 500
    sc = {**BASE, "swarm": {"count": n, "vehicle": "rc_truck", "spawn": {"radius": 180.0}}}
    fused, ref, s0 = models(sc)
    a, da = engine.advance(fused, s0, 3)
    b = numpy_run(ref, s0, 3)
    close(a.x, b[-1].x, scale=200.0)


# --- determinism -------------------------------------------------------------------------------


def test_chunks_are_bitwise_the_same_as_single_steps():
    fused, _, s0 = models("paper-circle")
    whole, dw = engine.advance(fused, s0, 25)
    part, _ = engine.advance(fused, s0, 10)
    part, dp = engine.advance(fused, part, 15)
    one = s0
    for _ in range(25):
        one, d1 = engine.step(fused, one)
    assert whole.x.tobytes() == part.x.tobytes() == one.x.tobytes()
    assert dw.nearest.tobytes() == dp.nearest.tobytes() == d1.nearest.tobytes()
    assert whole.step == 25


def test_fused_run_is_bitwise_repeatable():
    fused, _, s0 = models(CONFIGS["truck-path-ellipse"])
    a, _ = engine.advance(fused, s0, 50)
    b, _ = engine.advance(fused, s0, 50)
    assert a.x.tobytes() == b.x.tobytes()


def test_threaded_driver_is_bitwise_the_serial_kernel():
    """Any number of worker threads, dense and hashed layouts (small inputs, forced)."""
    for name in ("point-cw-radial-ellipse-obstacles", "truck-path-ellipse"):
        fused, _, s0 = models(CONFIGS[name])
        args, _ = compiled.kernel_args(fused, s0, 20)
        serial = loop.kernel_serial(*args)
        for workers in (1, 2, 3):
            par = threaded.run(args, workers)
            assert par[3:] == serial[3:]
            for p, q in zip(par[:3], serial[:3], strict=True):
                assert p.tobytes() == q.tobytes()
    pos = [[0.0, 0.0], [1e7, 0.0]] + [[2.0 * k, 1.0 * (k % 4)] for k in range(1, 300)]
    fused, _, s0 = models({**BASE, "swarm": {"vehicle": "point", "positions": pos}})
    args, _ = compiled.kernel_args(fused, s0, 3)
    serial, par = loop.kernel_serial(*args), threaded.run(args, 2)
    assert par[0].tobytes() == serial[0].tobytes()


def test_bitwise_the_same_with_one_or_two_numba_threads():
    n = compiled.PARALLEL_MIN + 100
    sc = {**BASE, "swarm": {"count": n, "vehicle": "point", "spawn": {"radius": 170.0}}}
    fused, _, s0 = models(sc)
    most = numba.config.NUMBA_NUM_THREADS
    try:
        numba.set_num_threads(1)
        one, _ = engine.advance(fused, s0, 4)
        numba.set_num_threads(min(2, most))
        two, _ = engine.advance(fused, s0, 4)
    finally:
        numba.set_num_threads(most)
    assert one.x.tobytes() == two.x.tobytes()


# --- the cut-off -------------------------------------------------------------------------------


def test_fused_cutoff_is_within_the_bound_of_the_exact_sum():
    """Fused (tol 1e-3) against the exact all-pairs numpy step (tol 0): each robot's command
    differs by at most the worst-case truncation bound, so the point's step by κ·dt times it."""
    tol = 1e-3
    pos = np.random.default_rng(4).uniform(-40.0, 40.0, (400, 2))
    sc = {**BASE, "swarm": {"vehicle": "point", "positions": pos.tolist()}}
    fused, ref, s0 = models(sc, [f"avoidance.tol={tol}", "vehicle.max_speed=1e6"])
    exact = replace(ref, avoidance=replace(ref.avoidance, tol=0.0, algorithm="allpairs"))
    a, _ = engine.step(fused, s0)
    b, _ = engine.step(exact, s0)
    av = fused.avoidance
    density = 400 / 80.0**2
    bound = neighbors.truncation_bound(
        av.alpha, av.omega, av.distance, av.shape, tol, 4 * density, worst_case=True
    )
    err = np.hypot(*(a.x[:, :2] - b.x[:, :2]).T) / (fused.vehicle.kappa * fused.dt)
    assert err.max() <= bound
    assert err.max() > 1e-6  # the cut-off is not vacuous


# --- backends, fallback, failures --------------------------------------------------------------


def test_backend_auto_falls_back_to_numpy_where_unsupported():
    sim = Simulation("paper-circle", overrides=['formation.gradient="scaled"'])
    auto = replace(sim.model, backend="auto")
    assert "gradient" in compiled.unsupported(auto)
    assert not compiled.use_fused(auto)
    a, _ = engine.step(auto, sim.state)
    b, _ = engine.step(replace(auto, backend="numpy"), sim.state)
    assert a.x.tobytes() == b.x.tobytes()
    with pytest.raises(ValueError, match="backend = 'numba'.*gradient = 'scaled'"):
        engine.step(replace(auto, backend="numba"), sim.state)


@pytest.mark.parametrize(
    "override",
    [
        'mode="literal"',
        "avoidance.tol=0.0",
        'formation.inner="s_attract"',
        'formation.perp="literal"',
    ],
)
def test_unsupported_forms_are_named(override):
    sim = Simulation("paper-circle", overrides=[override])
    assert compiled.unsupported(sim.model)
    assert not compiled.use_fused(replace(sim.model, backend="auto"))


def test_backend_numpy_forces_the_reference_and_auto_picks_numba():
    sim = Simulation("paper-circle")
    assert compiled.use_fused(replace(sim.model, backend="auto"))
    assert not compiled.use_fused(replace(sim.model, backend="numpy"))


def test_non_finite_state_stops_the_loop_there():
    fused, ref, s0 = models(CONFIGS["truck-no-avoidance-attract"])
    x = s0.x.copy()
    x[4, 3] = np.nan  # a live robot's speed
    bad = replace(s0, x=x)
    a, _ = engine.advance(fused, bad, 10)
    b, _ = engine.advance(ref, bad, 10)
    assert a.step == b.step == 1
    assert engine.nonfinite_report(fused, a) is not None
    np.testing.assert_array_equal(np.isfinite(a.x), np.isfinite(b.x))
    alive = s0.alive.copy()
    alive[4] = False  # the same NaN in a lost robot is frozen and harmless
    c, _ = engine.advance(fused, replace(bad, alive=alive), 10)
    assert c.step == 10 and engine.nonfinite_report(fused, c) is None


def test_bad_live_position_raises_like_numpy():
    fused, ref, s0 = models("paper-circle")
    x = s0.x.copy()
    x[0, 0] = np.inf
    for model in (fused, ref):
        with pytest.raises(ValueError, match="finite"), np.errstate(all="ignore"):
            engine.step(model, replace(s0, x=x))


def test_advance_checks_its_arguments():
    fused, ref, s0 = models("paper-circle")
    for model in (fused, ref):
        with pytest.raises(ValueError, match="n must be"):
            engine.advance(model, s0, 0)
    with pytest.raises(ValueError, match="columns"):
        engine.advance(fused, replace(s0, x=s0.x[:, :4]), 1)


def test_numba_backend_on_an_unsupported_model_fails_at_load_time():
    from swarmfield.scenario.build import build_model
    from swarmfield.scenario.load import ScenarioError, load_scenario

    sc = load_scenario("paper-circle", overrides=["engine.backend=numba", "mode=literal"])
    with pytest.raises(ScenarioError, match="engine.backend = 'numba': the compiled step"):
        build_model(sc)
