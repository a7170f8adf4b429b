"""The fused step (swarmfield.compiled) against the oracle (tests/oracles.py), against the
public array functions (``backend = "numpy"``), and its determinism.

For each configuration the swarm is first stepped by the fused step to a state where every
term acts; then (a) every term of the command, (b) one whole step (command and vehicle) are
compared with the oracle's, and (c) a short trajectory with the numpy backend.

Tolerances (why): the field terms agree to ~1e-16 absolute (the oracle evaluates the printed
1 − 1/(1 + e^(−z)), the library σ(−z)); the robot–robot sum may differ by the terms the cut-off
drops, each below ``avoidance.tol``, so by at most N·tol; the RC truck's step is compared with
a stiff ODE solver (LSODA at rtol 1e-12), so to 1e-8 of each state column's scale; the numpy
backend evaluates the same compiled equations in another order of calls: 1e-12.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numba
import numpy as np
import oracles as O
import pytest
from hypothesis import given
from hypothesis import strategies as st

from swarmfield import compiled, engine
from swarmfield.compiled import loop, threaded
from swarmfield.scenario.load import preset_names
from swarmfield.simulation import NonFiniteStateError, Simulation

pytestmark = [pytest.mark.filterwarnings("ignore::swarmfield.FeasibilityWarning")]

BASE = {"duration": 10.0, "seed": 3}
TILT = [0.0, 0.5, math.sqrt(3.0) / 2.0]

#: name → (scenario, overrides, warm-up steps, rows marked lost)
CONFIGS = {
    "paper-circle": ("paper-circle", [], 60, ()),
    "paper-literal": ("paper-literal", [], 60, (3,)),
    # Fig. 5–7: gradient "scaled", elliptical radius, a moving centre and attractive point
    "fig5-trajectory": ("paper-trajectory", ["path.start=0.0"], 200, ()),
    "fig6-nolimit": ("paper-trajectory-nolimit", ["path.start=0.0"], 200, ()),
    "fig7-obstacles": (
        "paper-obstacles",
        ["path.start=0.0", "swarm.spawn.radius=12.0"],
        200,
        (0,),
    ),  # fmt: skip
    "literal-on-a-path": (
        {
            **BASE,
            "mode": "literal",  # every printed form; eq. (16)'s S_attract second term
            "swarm": {"count": 12, "vehicle": "point", "spawn": {"radius": 15.0}},
            "formation": {"alpha": 0.02, "beta": 0.01, "d_c": 8.0},
            "path": {"waypoints": [[0.0, 0.0], [40.0, 30.0]], "speed": 2.0, "lead": 6.0},
            "obstacles": [{"center": [6.0, 4.0], "radius": 1.0}],
        },
        [],
        40,
        (5,),
    ),  # fmt: skip
    "inner-s-attract-point": (
        {
            **BASE,
            "swarm": {"count": 14, "vehicle": "unicycle", "spawn": {"radius": 12.0}},
            "formation": {"inner": "s_attract", "circulate": "none"},
            "attraction": {"point": [4.0, 3.0], "alpha": 0.4, "gain": 0.5},
        },
        [],
        40,
        (),
    ),  # fmt: skip
    "point-cw-radial-euclidean-heading": (
        {
            **BASE,
            "swarm": {"count": 40, "vehicle": "point", "spawn": {"radius": 25.0}},
            "formation": {
                "alpha": 3.0,
                "beta": 1.5,
                "circulate": "cw",
                "gradient": "radial",
                "radius": "euclidean",
                "orientation": 0.4,
            },
            "avoidance": {
                "shape": "gradient",
                "omega": 0.05,
                "obstacle_measure": "center",
                "obstacle_distance": 4.0,
            },
            "obstacles": [
                {"center": [3.0, 4.0], "radius": 1.0},
                {"center": [-8.0, 0.0], "radius": 2.0},
            ],
        },
        [],
        50,
        (2, 11, 30),
    ),  # fmt: skip
    "unicycle-none-nolimit-toward-literal-heading": (
        {
            **BASE,
            "swarm": {"count": 20, "vehicle": "unicycle", "spawn": {"radius": 20.0}},
            "vehicle": {"heading_setpoint": "literal"},
            "formation": {"circulate": "none", "limiting": False},
            "avoidance": {"direction": "toward", "obstacle_distance": 3.0},
            "obstacles": [{"center": [0.0, 0.0], "radius": 2.0}],
            "attraction": {
                "point": [30.0, 5.0],
                "shape": "gradient",
                "normal": "literal",
                "omega": 0.001,
            },
        },
        [],
        50,
        (),
    ),  # fmt: skip
    "truck-perp-and-n-perp-literal-cw": (
        "paper-circle",
        [
            'formation.perp="literal"',
            'formation.n_perp="literal"',
            'formation.circulate="cw"',
            "formation.alpha_perp=0.05",
        ],
        60,
        (),
    ),  # fmt: skip
    "raw-gradient-visible": (
        "paper-circle",
        [
            'formation.gradient="raw"',
            "formation.alpha=0.02",
            "formation.beta=0.01",
            'swarm.vehicle="point"',
        ],
        40,
        (),
    ),  # fmt: skip
    "auto-distance": (
        {
            **BASE,
            "swarm": {"count": 24, "vehicle": "point", "spawn": {"kind": "ring", "radius": 12.0}},
            "avoidance": {"distance": "auto", "auto_fraction": 1.2},
        },
        [],
        40,
        (4, 9),
    ),  # fmt: skip
    "no-avoidance-attract-gradient": (
        {
            **BASE,
            "swarm": {"count": 12, "vehicle": "rc_truck"},
            "avoidance": {"enabled": False},
            "attraction": {"point": [-20.0, 10.0], "shape": "gradient", "omega": 0.002},
            "obstacles": [{"center": [2.0, 2.0], "radius": 1.0}],
        },
        [],
        40,
        (),
    ),  # fmt: skip
    "ring-3d-tilted-path": (
        {
            **BASE,
            "dim": 3,
            "swarm": {
                "count": 12,
                "vehicle": "uav",
                "spawn": {"kind": "uniform_ball", "center": [0.0, 0.0, 0.0], "radius": 15.0},
            },
            "vehicle": {"max_accel": 20.0, "max_climb_rate": 4.0},
            "formation": {
                "center": [0.0, 0.0, 0.0],
                "alpha": 2.0,
                "beta": 1.0,
                "gamma": 0.5,
                "plane_normal": TILT,
                "alpha_in": 2.0,
                "alpha_plane": 2.0,
            },
            "avoidance": {"distance": "auto"},
            "attraction": {"gain": 0.4},
            "obstacles": [{"center": [5.0, 5.0, 3.0], "radius": 2.0}],
            "path": {
                "waypoints": [[0.0, 0.0, 0.0], [60.0, 20.0, 15.0]],
                "speed": 2.0,
                "lead": 30.0,
                "attract": "moving",
                "start": 0.1,
            },
        },
        [],
        60,
        (1,),
    ),  # fmt: skip
    "shell-3d-circulating": (
        {
            **BASE,
            "dim": 3,
            "swarm": {
                "count": 20,
                "vehicle": "uav",
                "spawn": {"kind": "uniform_ball", "center": [1.0, 2.0, 3.0], "radius": 15.0},
            },
            "formation": {
                "center": [1.0, 2.0, 3.0],
                "shape": "shell",
                "alpha": 1.0,
                "beta": 2.0,
                "gamma": 0.7,
                "plane_normal": TILT,
                "alpha_in": 2.0,
                "alpha_perp": 0.05,
                "orientation": 0.3,
            },
            "avoidance": {"distance": 3.0},
        },
        [],
        60,
        (),
    ),  # fmt: skip
    "points-3d-shell-auto": (
        {
            **BASE,
            "dim": 3,
            "swarm": {
                "count": 16,
                "vehicle": "point",
                "spawn": {"kind": "uniform_ball", "center": [0.0, 0.0, 0.0], "radius": 12.0},
            },
            "formation": {"center": [0.0, 0.0, 0.0], "shape": "shell", "circulate": "none"},
            "avoidance": {"distance": "auto"},
        },
        [],
        30,
        (3,),
    ),  # fmt: skip
    "uav-2d": (
        {
            **BASE,
            "swarm": {"count": 10, "vehicle": "uav", "spawn": {"radius": 14.0}},
            "vehicle": {"max_accel": 10.0},
        },
        [],
        60,
        (),
    ),  # fmt: skip
    "mixed-groups": (
        {
            **BASE,
            "swarm": {
                "groups": [
                    {
                        "name": "trucks",
                        "count": 6,
                        "vehicle": {"model": "rc_truck", "kp": 5.0},
                        "spawn": {"radius": 14.0},
                    },
                    {
                        "name": "unicycles",
                        "count": 6,
                        "vehicle": "unicycle",
                        "spawn": {"radius": 14.0},
                        "avoidance": {"distance": 4.0, "shape": "gradient", "omega": 0.05},
                    },
                    {
                        "name": "points",
                        "count": 6,
                        "vehicle": "point",
                        "spawn": {"radius": 14.0},
                        "formation": {"d_c": 15.0, "circulate": "cw", "alpha_in": 2.0},
                    },
                    {
                        "name": "quiet",
                        "count": 3,
                        "vehicle": "point",
                        "spawn": {"radius": 6.0},
                        "avoidance": {"enabled": False},
                    },
                ]
            },
            "vehicle": {"kappa": 8.0},
            "obstacles": [{"center": [-4.0, 3.0], "radius": 1.5}],
            "attraction": {"point": [15.0, -5.0], "gain": 0.2},
        },
        [],
        60,
        (2, 9, 19),
    ),  # fmt: skip
}
KERNEL = [n for n in CONFIGS if not n.startswith("fig")]  # small enough with the JIT off


def setup(name, backend="numba"):
    """The model (with ``backend``) and the state after the warm-up, with rows marked lost."""
    scenario, overrides, warm, lost = CONFIGS[name]
    sim = Simulation(scenario, overrides=[*overrides, f'engine.backend="{backend}"'])
    sim.step(warm)
    state = sim.state
    if lost:
        alive = state.alive.copy()
        alive[list(lost)] = False
        state = replace(state, alive=alive)
    return sim.model, state


def cutoff_slack(model, state):
    """What the cut-off may drop from a robot's sum: N·tol."""
    tols = [g.avoidance.tol for g in model.groups if g.avoidance is not None]
    return state.n * max(tols, default=0.0)


def assert_state_close(a, b, alive):
    """State blocks equal to 1e-8 of each column's scale (1e-12 ft at least); lost rows bitwise."""
    scale = np.maximum(np.abs(b).max(axis=0), 1e-4)
    ratio = np.abs(a - b) / (1e-8 * scale + 1e-12)
    assert np.all(ratio <= 1.0), f"worst column {int(np.argmax(ratio.max(axis=0)))}: {ratio.max()}"
    np.testing.assert_array_equal(a[~alive], b[~alive])


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.kernel) if n in KERNEL
                                  else n for n in CONFIGS])  # fmt: skip
def test_fused_terms_equal_the_oracle(name):
    model, s = setup(name)
    ref = model.reference.at(engine.time_of(model, s))
    got, diag = engine.command_terms(model, s.positions, s.alive, ref, s.group)
    want, nearest, clearance = O.command_terms(model, s.positions, s.alive, ref, s.group)
    for term in O.TERMS:
        atol = 1e-13 + (cutoff_slack(model, s) if term == "robots" else 0.0)
        np.testing.assert_allclose(got[term], want[term], rtol=1e-10, atol=atol, err_msg=term)
    total, _ = engine.command(model, s.positions, s.alive, ref, s.group)
    np.testing.assert_allclose(total, O.command(model, s.positions, s.alive, ref, s.group),
                               rtol=1e-10, atol=1e-13 + cutoff_slack(model, s))  # fmt: skip
    assert np.all(total[~s.alive] == 0.0)
    ok = np.isfinite(diag.nearest)
    np.testing.assert_allclose(diag.nearest[ok], nearest[ok], rtol=1e-12)
    np.testing.assert_allclose(diag.clearance, clearance, rtol=1e-12)
    dists = O.avoidance_distances(model, s.alive, s.group)
    np.testing.assert_allclose(diag.distances, dists, rtol=1e-6)  # Ramanujan, Thomsen


def test_the_configurations_exercise_every_term():
    """Not vacuous: across the configurations every term of eq. (15)/(16) acts."""
    seen = dict.fromkeys(O.TERMS, 0.0)
    for name in ("paper-circle", "literal-on-a-path", "ring-3d-tilted-path", "mixed-groups"):
        model, s = setup(name)
        ref = model.reference.at(engine.time_of(model, s))
        terms, _, _ = O.command_terms(model, s.positions, s.alive, ref, s.group)
        for k in O.TERMS:
            seen[k] = max(seen[k], float(np.abs(terms[k]).max()))
    assert all(v > 1e-3 for v in seen.values()), seen


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.kernel) if n in KERNEL
                                  else n for n in CONFIGS])  # fmt: skip
def test_fused_step_equals_the_oracle(name):
    model, s = setup(name)
    new, _ = engine.step(model, s)
    assert new.step == s.step + 1
    # (the cut-off's N·tol moves a robot by at most κ·dt·N·tol, far below the tolerance)
    assert_state_close(new.x, O.step(model, s), s.alive)


@pytest.mark.kernel
@pytest.mark.parametrize(
    "name",
    [
        "paper-literal",
        "literal-on-a-path",
        "mixed-groups",
        "ring-3d-tilted-path",
        "shell-3d-circulating",
        "uav-2d",
    ],
)
def test_fused_equals_the_numpy_backend(name):
    model, s0 = setup(name)
    numpy_model = replace(model, backend="numpy")
    a, b = s0, s0
    for _ in range(3):
        a, da = engine.advance(model, a, 10)
        b, db = engine.advance(numpy_model, b, 10)
        np.testing.assert_allclose(a.x, b.x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(da.nearest, db.nearest, rtol=1e-12)
        np.testing.assert_allclose(da.clearance, db.clearance, rtol=1e-12)
    assert a.step == b.step == s0.step + 30


@pytest.mark.kernel
def test_numpy_backend_runs_inner_s_attract_without_an_attractive_point():
    """The printed eq. (16) with ``path.attract = "moving"``: while the centre waits there is
    no attractive point; the fused step uses ρ_attract = 0 (S_attract = 0) and so must
    ``backend = "numpy"``."""
    sim = Simulation("paper-trajectory", overrides=['formation.inner="s_attract"',
                                                    'path.attract="moving"'])  # fmt: skip
    assert sim.reference().attract is None
    fused, _ = engine.advance(replace(sim.model, backend="numba"), sim.state, 5)
    numpy_, _ = engine.advance(replace(sim.model, backend="numpy"), sim.state, 5)
    np.testing.assert_allclose(fused.x, numpy_.x, rtol=1e-12, atol=1e-12)


def test_every_preset_runs_on_the_fused_step():
    for name in preset_names():
        sim = Simulation(name, overrides=['engine.backend="numba"'])
        sim.step(3)
        assert np.isfinite(sim.state.x).all()


# --- determinism ----------------------------------------------------------------------------------


@pytest.mark.kernel
@pytest.mark.parametrize(
    "name", ["paper-circle", "fig5-trajectory", "mixed-groups", "ring-3d-tilted-path"]
)
def test_any_split_into_advance_calls_is_bitwise_the_same(name):
    model, s0 = setup(name)
    whole, dw = engine.advance(model, s0, 25)
    part, _ = engine.advance(model, s0, 10)
    part, dp = engine.advance(model, part, 15)
    one = s0
    for _ in range(25):
        one, d1 = engine.step(model, one)
    assert whole.x.tobytes() == part.x.tobytes() == one.x.tobytes()
    assert dw.nearest.tobytes() == dp.nearest.tobytes() == d1.nearest.tobytes()
    assert dw.clearance.tobytes() == dp.clearance.tobytes() == d1.clearance.tobytes()
    assert whole.step == s0.step + 25


def far_swarm(dim):
    """Points with one robot 10⁷ ft away: the hashed cell table."""
    pos = [[0.0] * dim, [1e7] + [0.0] * (dim - 1)]
    pos += [[2.0 * k, 1.0 * (k % 4)] + [0.5 * (k % 3)] * (dim - 2) for k in range(1, 120)]
    sc = {**BASE, "dim": dim, "swarm": {"vehicle": "point", "positions": pos}}
    if dim == 3:
        sc["formation"] = {"center": [0.0, 0.0, 0.0]}
    return Simulation(sc).model, Simulation(sc).state


@pytest.mark.kernel
def test_threaded_driver_is_bitwise_the_serial_kernel():
    """Any number of worker threads; dense, hashed and all-pairs layouts; 2D and 3D; mixed
    avoidance classes (small inputs, the drivers called directly)."""
    cases = [setup(n) for n in ("point-cw-radial-euclidean-heading", "paper-literal",
                                "mixed-groups", "ring-3d-tilted-path")]  # fmt: skip
    cases += [far_swarm(2), far_swarm(3)]
    for model, s0 in cases:
        args, _ = compiled.kernel_args(model, s0, 12)
        serial = loop.kernel_serial(*args)
        for workers in (1, 2, 3):
            par = threaded.run(args, workers)
            assert par[3:5] == serial[3:5]
            for p, q in zip(par[:3] + par[5:], serial[:3] + serial[5:], strict=True):
                assert p.tobytes() == q.tobytes()


def test_work_is_shared_by_no_more_threads_than_asked():
    """``threaded._share`` runs every item once, in order of the results, on the calling
    thread and at most ``helpers`` pool threads (none for one worker)."""
    import threading
    from concurrent.futures import ThreadPoolExecutor

    for helpers in (0, 1, 3):
        seen: set[int] = set()
        with ThreadPoolExecutor(max_workers=max(helpers, 1)) as pool:

            def work(i, seen=seen):
                seen.add(threading.get_ident())
                threading.Event().wait(0.002)  # long enough for the pool threads to join in
                return i * i

            out = threaded._share(pool, helpers, work, [(i,) for i in range(12)])
        assert out == [i * i for i in range(12)]
        assert len(seen) <= 1 + helpers
        if helpers == 0:
            assert seen == {threading.get_ident()}


@pytest.mark.kernel
def test_the_threaded_driver_uses_as_many_threads_as_asked(monkeypatch):
    """``threaded.run(args, w)`` shares each part among the calling thread and w − 1 pool
    threads: one worker is the calling thread alone."""
    model, s0 = setup("point-cw-radial-euclidean-heading")
    args, _ = compiled.kernel_args(model, s0, 2)
    asked = []
    real_share, real_items = threaded._share, threaded._items

    def spy_share(pool, helpers, fn, argsets):
        asked.append(helpers)
        return real_share(pool, helpers, fn, argsets)

    def spy_items(pool, helpers, fn, bounds, *rest):
        asked.append(helpers)
        return real_items(pool, helpers, fn, bounds, *rest)

    monkeypatch.setattr(threaded, "_share", spy_share)
    monkeypatch.setattr(threaded, "_items", spy_items)
    for workers in (1, 2, 3):
        asked.clear()
        threaded.run(args, workers)
        assert asked and set(asked) == {workers - 1}, (workers, asked)


@pytest.mark.kernel
def test_work_items_taken_in_turn_are_each_done_once_whoever_starts_late():
    """``threaded._items``: the threads take a part's items in turn in compiled code (an
    atomic counter); every item is done exactly once, on at most 1 + helpers threads, and
    the call returns only when all are done, even where the pool thread starts late (it then
    takes fewer, or none); an exception in a pool thread is raised by the call."""
    import threading
    from concurrent.futures import ThreadPoolExecutor

    from swarmfield.compiled import parts

    bounds = np.arange(0, 20_001, 100, dtype=np.int64)  # 200 items of 100 robots
    m = int(bounds[-1])
    model, s0 = setup("point-cw-radial-euclidean-heading")
    args, _ = compiled.kernel_args(model, s0, 1)
    x0, _, act, group, _, R, tb = args
    rows = np.tile(x0[act[:1]], (m, 1))  # one robot's row, m times: every item the same work
    X, ids, grp = parts.gather(rows, np.arange(m), np.zeros(m, dtype=np.int64))
    ws = parts.new_workspace(m)
    parts.build(X, ids, grp, tb, ws)
    want = np.empty_like(X)
    parts.rows(0, m, X, ws, R, 0, tb, want, np.empty(m), np.empty(m))
    for helpers, late in ((0, 0.0), (1, 0.0), (1, 0.05), (3, 0.0)):
        XN = np.full_like(X, np.nan)
        out = np.full((bounds.size - 1, 3), np.nan)
        with ThreadPoolExecutor(max_workers=max(helpers, 1)) as pool:
            if late:  # the pool thread busy for a while: the calling thread does every item
                pool.submit(threading.Event().wait, late)
            threaded._items(pool, helpers, parts.rows_items, bounds, X, ws, R, 0, tb, XN,
                            np.empty(m), np.empty(m), np.bool_(False), ws.sp, out)  # fmt: skip
            # (checked before the pool is shut down, which waits for its threads)
            assert XN.tobytes() == want.tobytes(), (helpers, late)
            assert np.all(out[:, 0] == 0.0), (helpers, late)  # each item's count of bad rows
    with ThreadPoolExecutor(max_workers=1) as pool:  # a pool thread that fails: raised here
        with pytest.raises(ValueError, match="boom"):

            def boom(bounds, ctl, *rest):
                if threading.current_thread() is threading.main_thread():
                    threading.Event().wait(0.05)  # leaves the first item to the pool thread
                    ctl[1] += bounds.size - 2  # … and counts the others done
                    return
                ctl[0] += 1  # takes an item and fails in it: it is never counted done
                raise ValueError("boom")

            threaded._items(pool, 1, boom, bounds)


@pytest.mark.kernel
def test_the_order_robots_start_in_changes_no_bit():
    """The kernels keep the robots in any order they are handed (``act``) until the first
    cell list sorts them; :func:`compiled.advance` hands a large swarm the order its last
    call ended in. Shuffled, reversed or the last call's order: the same bits, serial or
    threaded, and a call from the hinted order returns what a fresh model's call returns."""
    pos = np.random.default_rng(7).uniform(-60.0, 60.0, (compiled.ORDER_HINT_MIN + 200, 2))
    sc = {**BASE, "swarm": {"vehicle": "rc_truck", "positions": pos.tolist()}}
    model, s0 = setup_raw(sc, [])
    args, _ = compiled.kernel_args(model, s0, 3)
    ref = loop.kernel_serial(*args)
    act = args[2]
    rng = np.random.default_rng(1)
    for order in (act[::-1].copy(), rng.permutation(act), ref[5]):
        moved = (*args[:2], order, *args[3:])
        for out in (loop.kernel_serial(*moved), threaded.run(moved, 2)):
            assert out[3:5] == ref[3:5]
            for p, q in zip(out[:3], ref[:3], strict=True):
                assert p.tobytes() == q.tobytes()
    first, _ = engine.advance(model, s0, 3)  # no hint yet: rows in ascending order
    again, _ = engine.advance(model, s0, 3)  # starts from the order the first call ended in
    fresh, _ = engine.advance(replace(model), s0, 3)  # a new model: no hint
    assert again.x.tobytes() == first.x.tobytes() == fresh.x.tobytes()
    assert compiled._static(replace(model)).order is None
    st = compiled._static(model)
    st.order = np.arange(act.size) + 5  # rows past a smaller state's end: not a hint for it
    assert st.order_for(np.arange(act.size), np.ones(act.size, dtype=bool)) is not st.order


@given(
    counts=st.lists(st.integers(0, 500), min_size=1, max_size=60),
    per_layer=st.integers(1, 4),
    phase=st.integers(0, 1),
    parts=st.integers(1, 6),
)
def test_layer_splits_cover_every_layer_of_the_phase_once(counts, per_layer, phase, parts):
    """The threaded sweep's work items: contiguous ranges of the phase's layers, each once, in
    order, at most ``parts`` of them, none empty; no item holds more robots than an equal
    share plus its heaviest layer (a disc's middle rows hold most of its robots)."""
    cells_counts = np.repeat(np.asarray(counts), per_layer) // per_layer
    starts = np.concatenate(([0], np.cumsum(cells_counts)))
    layers = len(counts)
    splits = threaded._layer_splits(starts, per_layer, layers, phase, parts)
    tasks = (layers - phase + 1) // 2
    flat = [t for a, b in splits for t in range(a, b)]
    assert flat == list(range(tasks))
    assert len(splits) <= parts and all(b > a for a, b in splits)
    load = np.diff(starts[np.arange(layers + 1) * per_layer])[phase::2] + 1.0
    for a, b in splits:
        assert load[a:b].sum() <= load.sum() / len(splits) + load.max() + 1e-9


@pytest.mark.kernel
def test_advance_is_bitwise_the_same_on_one_or_two_numba_threads(monkeypatch):
    model, s0 = setup("mixed-groups")
    serial, _ = engine.advance(model, s0, 8)
    calls = []
    real = threaded.run

    def spy(args, workers):
        calls.append(workers)
        return real(args, workers)

    monkeypatch.setattr(compiled, "PARALLEL_MIN", 1)
    monkeypatch.setattr(threaded, "run", spy)
    most = numba.config.NUMBA_NUM_THREADS
    out = {}
    try:
        for n in sorted({1, min(2, most)}):
            numba.set_num_threads(n)
            out[n], _ = engine.advance(model, s0, 8)
    finally:
        numba.set_num_threads(most)
    assert calls[-1] == min(2, most)  # the threaded driver ran, on that many threads
    for state in out.values():
        assert state.x.tobytes() == serial.x.tobytes()


# --- the cut-off --------------------------------------------------------------------------------


def test_fused_cutoff_is_within_the_bound_of_the_exact_sum():
    """Fused (tol 1e-3) against the exact all-pairs sum (tol 0): each robot's command differs
    by at most the worst-case truncation bound, so the point's step by κ·dt times it."""
    from swarmfield.fields.avoidance import truncation_bound

    tol = 1e-3
    pos = np.random.default_rng(4).uniform(-40.0, 40.0, (400, 2))
    sc = {**BASE, "swarm": {"vehicle": "point", "positions": pos.tolist()}}
    model, s0 = setup_raw(sc, [f"avoidance.tol={tol}", "vehicle.max_speed=1e6"])
    exact = replace(model, groups=(replace(model.groups[0], avoidance=replace(
        model.avoidance, tol=0.0, algorithm="allpairs")),))  # fmt: skip
    a, _ = engine.step(model, s0)
    b, _ = engine.step(exact, s0)
    av = model.avoidance
    density = 400 / 80.0**2
    bound = truncation_bound(av.alpha, av.omega, av.distance, av.shape, tol, 4 * density,
                             worst_case=True)  # fmt: skip
    err = np.hypot(*(a.x[:, :2] - b.x[:, :2]).T) / (model.vehicle.kappa * model.dt)
    assert err.max() <= bound
    assert err.max() > 1e-6  # the cut-off is not vacuous


def setup_raw(sc, overrides=()):
    sim = Simulation(sc, overrides=list(overrides))
    return sim.model, sim.state


# --- failures -------------------------------------------------------------------------------------


@pytest.mark.kernel
def test_non_finite_state_stops_the_loop_there():
    model, s0 = setup("no-avoidance-attract-gradient")
    x = s0.x.copy()
    x[4, model.columns.index("speed")] = np.nan  # a live robot's speed
    bad = replace(s0, x=x)
    a, _ = engine.advance(model, bad, 10)
    b, _ = engine.advance(replace(model, backend="numpy"), bad, 10)
    assert a.step == b.step == s0.step + 1
    assert engine.nonfinite_report(model, a).startswith("robot 4 has a non-finite state")
    np.testing.assert_array_equal(np.isfinite(a.x), np.isfinite(b.x))
    alive = s0.alive.copy()
    alive[4] = False  # the same NaN in a lost robot is frozen and harmless
    c, _ = engine.advance(model, replace(bad, alive=alive), 10)
    assert c.step == s0.step + 10 and engine.nonfinite_report(model, c) is None
    np.testing.assert_array_equal(c.x[4], bad.x[4])


def test_non_finite_state_in_a_simulation_names_the_robot():
    sim = Simulation({**BASE, "swarm": {"count": 4, "vehicle": "uav", "spawn": {"radius": 5}}})
    sim.step(3)
    sim.state.x[2, sim.model.columns.index("vx")] = np.inf
    with pytest.raises(NonFiniteStateError, match=r"^robot 2 has a non-finite state at t = 0\.04"):
        sim.step(10)
    assert sim.state.step == 3  # the last finite state


@pytest.mark.kernel
@pytest.mark.parametrize("bad", [np.inf, np.nan, 1e200])
def test_bad_live_position_raises_on_both_backends(bad):
    model, s0 = setup("paper-circle")
    x = s0.x.copy()
    x[0, 0] = bad
    for m in (model, replace(model, backend="numpy")):
        with pytest.raises(ValueError, match="finite"), np.errstate(all="ignore"):
            engine.step(m, replace(s0, x=x))
    alive = s0.alive.copy()
    alive[0] = False  # a lost robot's position is never read
    a, _ = engine.step(model, replace(s0, x=x, alive=alive))
    assert np.isfinite(a.x[1:]).all()


@pytest.mark.kernel
def test_advance_checks_its_arguments():
    model, s0 = setup("paper-circle")
    for m in (model, replace(model, backend="numpy")):
        with pytest.raises(ValueError, match="n must be"):
            engine.advance(m, s0, 0)
    with pytest.raises(ValueError, match="columns"):
        engine.advance(model, replace(s0, x=s0.x[:, :4]), 1)
    with pytest.raises(ValueError, match="backend"):
        replace(model, backend="cuda")


def _scratch_addresses(pad: int):
    """A compiled function holding three scratch arrays (``pad`` ints, then 24 and 40 floats)
    that writes where each starts, modulo 64, into ``out``."""
    from swarmfield._scratch import floats, ints

    @numba.njit(error_model="numpy")
    def addresses(out):
        p = ints(pad)
        a = floats(24)
        b = floats(40)
        for i in range(pad):
            p[i] = i
        a[0] = 1.0
        b[0] = 2.0
        out[0] = p.ctypes.data % 64
        out[1] = a.ctypes.data % 64
        out[2] = b.ctypes.data % 64
        return p[pad - 1] + a[0] + b[0]

    return addresses


@pytest.mark.parametrize("pad", [1, 2, 3, 5])
def test_scratch_arrays_start_on_a_cache_line(pad):
    """Every scratch array on the stack starts on a 64-byte boundary, whatever else the frame
    holds: the vectorised stages load and store it 64 bytes at a time, and a misaligned array
    splits each of those over two cache lines (at the element's own 8 bytes they started 40
    bytes in here, and the per-robot pass ran up to a quarter slower from one driver than
    from another)."""
    out = np.full(3, -1, dtype=np.int64)
    assert _scratch_addresses(pad)(out) == pad - 1 + 3.0
    assert out.tolist() == [0, 0, 0]
