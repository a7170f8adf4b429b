"""The fused step's neighbour list (a Verlet list with a skin, ``engine.neighbour_skin``).

For a large swarm with avoidance the step keeps the pairs within r_c + skin over several
steps and rebuilds the list only when a robot has moved half the skin; the state carries
where each robot was at the build (``SwarmState.neighbour_ref``), so that any split of a run
into calls, any number of threads and a resume from a checkpoint give the same bits.

The swarms here are 400 to 1000 robots with :data:`swarmfield.compiled.LIST_MIN` patched
down, and a coarse cut-off (``avoidance.tol`` = 1e-4): a pair that the list missed would then
change a robot's command by ~1e-4 ft/s, so its step by ~1e-6 ft, far above :data:`TOL_FT`,
while a list that holds every pair changes only the order of the additions (~1e-12 ft).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from functools import cache

import numba
import numpy as np
import pytest
from helpers import ReferenceRun, SigintAt
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarmfield import compiled, engine
from swarmfield import run as run_module
from swarmfield.compiled import threaded
from swarmfield.fields.avoidance import cutoff_radius
from swarmfield.neighbors import verlet
from swarmfield.record import checkpoint as ckpt
from swarmfield.record.recorder import read_manifest
from swarmfield.run import RunInterrupted, run
from swarmfield.scenario.load import ScenarioError, load_scenario
from swarmfield.simulation import Simulation

pytestmark = [pytest.mark.filterwarnings("ignore::swarmfield.FeasibilityWarning")]

#: The list against the cell list (skin 0) over a run: the sums differ in the order of their
#: additions only (measured ~1e-11 ft); a missed pair moves a robot by ~1e-6 ft per step.
TOL_FT = 1e-9
#: compiled.LIST_MIN in these tests: every swarm here keeps a list.
SMALL = 64
#: The avoidance cut-off tolerance of these swarms (see the module docstring).
AVOID_TOL = 1e-4
#: Neighbours within the cut-off at the spawn density.
NEIGHBOURS = 15.0
#: Each case's skin (ft): the robots outrun it within a few steps (the trucks' and points'
#: top speed is 0.2 ft a step, the UAVs accelerate from rest), so the list is rebuilt many
#: times, and kept in between.
SKINS = {"trucks-2d": 1.0, "uav-3d": 0.2, "mixed-groups": 1.0, "clusters": 1.0}
STEPS = 30


@pytest.fixture(autouse=True)
def small_lists(monkeypatch):
    """Lists for these small swarms, and (as for every swarm of LIST_MIN robots and more) each
    call starting from the order the model's last call ended in."""
    monkeypatch.setattr(compiled, "LIST_MIN", SMALL)
    monkeypatch.setattr(compiled, "ORDER_HINT_MIN", SMALL)


def rc_default() -> float:
    """The cut-off (ft) of the default avoidance (α 8, ω 0.005, D 6 ft) at AVOID_TOL."""
    return cutoff_radius(8.0, 0.005, 6.0, "unit", AVOID_TOL)


def swarm(n: int, vehicle: str) -> dict:
    """``n`` robots of one vehicle at ~NEIGHBOURS neighbours within r_c, circling a ring
    (2D) or spreading over a shell (``vehicle = "uav"``: 3D)."""
    rc = rc_default()
    three = vehicle == "uav"
    r = rc * (n / NEIGHBOURS) ** (1 / 3) if three else rc * math.sqrt(n / NEIGHBOURS)
    kind = "uniform_ball" if three else "uniform_disc"
    sc: dict = {
        "duration": 1.0,
        "dt": 0.01,
        "seed": 5,
        "formation": {"d_c": 0.8 * r},
        "avoidance": {"tol": AVOID_TOL},
        "swarm": {"count": n, "vehicle": vehicle, "spawn": {"kind": kind, "radius": r}},
    }
    if three:
        sc["dim"] = 3
        sc["formation"].update(shape="shell", center=[0.0, 0.0, 0.0])
        sc["swarm"]["spawn"]["center"] = [0.0, 0.0, 0.0]
    return sc


def mixed() -> dict:
    """Four groups in one disc: other vehicles, avoidance distances, shapes and formations;
    one group does not avoid at all."""
    r = rc_default() * math.sqrt(500 / NEIGHBOURS)
    spawn = {"radius": r}
    return {
        "duration": 1.0,
        "dt": 0.01,
        "seed": 8,
        "avoidance": {"tol": AVOID_TOL},
        "formation": {"d_c": 0.8 * r},
        "swarm": {
            "groups": [
                {"name": "trucks", "count": 150, "vehicle": "rc_truck", "spawn": spawn},
                {
                    "name": "unicycles",
                    "count": 150,
                    "vehicle": "unicycle",
                    "spawn": spawn,
                    "avoidance": {"distance": 4.0, "shape": "gradient", "omega": 0.05},
                },
                {
                    "name": "points",
                    "count": 150,
                    "vehicle": "point",
                    "spawn": spawn,
                    "formation": {"d_c": 0.5 * r, "circulate": "cw"},
                },
                {
                    "name": "quiet",
                    "count": 50,
                    "vehicle": "point",
                    "spawn": spawn,
                    "avoidance": {"enabled": False},
                },
            ]
        },
        "obstacles": [{"center": [0.3 * r, 0.0], "radius": 3.0}],
    }


def disc(rng, n: int, radius: float) -> np.ndarray:
    """``n`` points uniform in a disc of ``radius`` ft around the origin, (n, 2)."""
    rad = radius * np.sqrt(rng.random(n))
    th = rng.uniform(-np.pi, np.pi, n)
    return np.stack([rad * np.cos(th), rad * np.sin(th)], axis=1)


def trucks_at(pos: np.ndarray, d_c: float, **extra) -> dict:
    """A scenario of rc_trucks at the positions ``pos`` (ft), ring radius ``d_c``."""
    return {
        "duration": 1.0,
        "dt": 0.01,
        "seed": 2,
        **extra,
        "formation": {"d_c": d_c},
        "swarm": {"vehicle": "rc_truck", "positions": pos.tolist()},
    }


def clusters() -> dict:
    """Two clusters 10⁴ ft apart: the box of the cells holds more than 4m + 64 of them, so
    the cell layout is hashed (and the list is not kept: the cells are swept directly)."""
    rng = np.random.default_rng(3)
    r = rc_default() * math.sqrt(300 / NEIGHBOURS)
    pos = np.concatenate([disc(rng, 300, r) + [cx, 0.0] for cx in (0.0, 1e4)])
    return trucks_at(pos, 0.8 * r, avoidance={"tol": AVOID_TOL})


CASES = {
    "trucks-2d": lambda: swarm(1000, "rc_truck"),
    "uav-3d": lambda: swarm(800, "uav"),
    "mixed-groups": mixed,
}
#: Rows marked lost in a case (they keep their rows, stay frozen and are in no list).
LOST = {"mixed-groups": (3, 160, 320, 480)}


@cache
def _setup(name: str):
    sc = clusters() if name == "clusters" else CASES[name]()
    sim = Simulation(sc, overrides=['engine.backend="numba"'])
    state = sim.state
    if name in LOST:
        alive = state.alive.copy()
        alive[list(LOST[name])] = False
        state = replace(state, alive=alive)
    return sim.model, state


def setup(name: str, skin: float | None | str = "case"):
    """The model of case ``name`` with ``engine.neighbour_skin = skin`` (default: the case's,
    :data:`SKINS`) and its first state."""
    model, state = _setup(name)
    return replace(model, neighbour_skin=SKINS[name] if skin == "case" else skin), state


def list_radius(model, state) -> float:
    """r_c + skin (ft): the radius the list of ``model`` is built at."""
    args, _ = compiled.kernel_args(model, state, 1)
    tb = args[6]
    return tb.rc + compiled.skin_for(model, tb, int(state.alive.sum()))


def stepwise(model, state, steps=STEPS):
    """``steps`` calls of one step each: the states after each."""
    out = []
    for _ in range(steps):
        state, diag = engine.advance(model, state, 1)
        out.append((state, diag))
    return out


def rebuilds(states) -> tuple[int, int]:
    """(steps that rebuilt the list, steps that kept it), from the refs the states carry."""
    refs = [s.neighbour_ref for s in states]
    new = sum(not np.array_equal(a, b, equal_nan=True) for a, b in itertools.pairwise(refs))
    return new, len(refs) - 1 - new


def assert_listed(model, state):
    """``state`` carries a list's ref: finite rows exactly for the live robots, at r_c + skin."""
    ref = state.neighbour_ref
    assert ref is not None and ref.shape == (state.n, 4)
    live = state.alive
    assert np.isfinite(ref[live]).all()
    assert np.isnan(ref[~live]).all()
    assert np.all(ref[live, 3] == list_radius(model, state))
    if model.dim == 2:
        assert np.all(ref[live, 2] == 0.0)


def same_bits(a, b) -> bool:
    return a.x.tobytes() == b.x.tobytes() and _ref_bytes(a) == _ref_bytes(b)


def _ref_bytes(s) -> bytes | None:
    return None if s.neighbour_ref is None else s.neighbour_ref.tobytes()


# --- the list changes only the order of the additions ---------------------------------------------


@pytest.mark.parametrize("name", list(CASES))
def test_the_list_follows_the_cell_list_to_rounding(name):
    model, s0 = setup(name)
    listed = stepwise(model, s0)
    plain = stepwise(replace(model, neighbour_skin=0.0), s0)
    worst = 0.0
    for (a, da), (b, db) in zip(listed, plain, strict=True):
        assert_listed(model, a)
        assert b.neighbour_ref is None  # skin 0: the cell list every step
        worst = max(worst, float(np.abs(a.x - b.x).max()))
        both = np.isfinite(db.nearest)
        np.testing.assert_array_equal(np.isfinite(da.nearest), both)
        np.testing.assert_allclose(da.nearest[both], db.nearest[both], rtol=0, atol=TOL_FT)
    assert worst <= TOL_FT, worst
    new, kept = rebuilds([s0] + [s for s, _ in listed])
    assert new >= 3 and kept >= 3, (new, kept)  # rebuilt several times, and kept in between
    moved = np.abs(listed[-1][0].positions - s0.positions).max()
    assert moved > 3 * model.neighbour_skin  # the robots outran the skin several times over
    lost = ~s0.alive
    np.testing.assert_array_equal(listed[-1][0].x[lost], s0.x[lost])  # lost robots frozen


def test_the_auto_skin_keeps_a_list_too():
    """``neighbour_skin = None`` ("auto"): the larger of AUTO_SKIN × r_c and AUTO_STEPS steps
    at the top speed, at most r_c; the same trajectory to rounding."""
    model, s0 = setup("trucks-2d", None)
    a, _ = engine.advance(model, s0, STEPS)
    b, _ = engine.advance(replace(model, neighbour_skin=0.0), s0, STEPS)
    assert_listed(model, a)
    args, _ = compiled.kernel_args(model, s0, 1)
    rc = args[6].rc
    step = model.vehicle.max_speed * model.dt  # ft a truck covers in a step at 20 ft/s
    want = min(max(compiled.AUTO_SKIN * rc, compiled.AUTO_STEPS * step), rc)
    assert list_radius(model, s0) == pytest.approx(rc + want)
    assert np.abs(a.x - b.x).max() <= TOL_FT


@pytest.mark.parametrize(
    "speed, skin",
    [(0.5, "fraction"), (20.0, "steps"), (1e6, "cut-off")],
)
def test_the_auto_skin_follows_the_top_speed(speed, skin):
    """Slow vehicles: AUTO_SKIN × r_c; fast ones: AUTO_STEPS steps at the top speed; never
    more than r_c (a vehicle of 10⁶ ft/s would otherwise list the whole swarm)."""
    model, s0 = setup("trucks-2d", None)
    model = replace(model, groups=(replace(model.groups[0], vehicle=replace(
        model.vehicle, max_speed=speed)),))  # fmt: skip
    args, _ = compiled.kernel_args(model, s0, 1)
    rc = args[6].rc
    got = compiled.skin_for(model, args[6], int(s0.alive.sum()))
    want = {"fraction": compiled.AUTO_SKIN * rc, "steps": compiled.AUTO_STEPS * speed * model.dt,
            "cut-off": rc}[skin]  # fmt: skip
    assert got == pytest.approx(want)


def test_no_list_for_few_robots_no_avoidance_or_no_cut_off(monkeypatch):
    """Fewer than LIST_MIN live robots, no group avoiding, or all pairs (tol = 0): no list."""
    model, s0 = setup("trucks-2d")
    monkeypatch.setattr(compiled, "LIST_MIN", s0.n + 1)
    assert engine.advance(model, s0, 2)[0].neighbour_ref is None
    monkeypatch.setattr(compiled, "LIST_MIN", s0.n)
    assert engine.advance(model, s0, 2)[0].neighbour_ref is not None
    mixed_model, m0 = setup("mixed-groups")
    live = int(m0.alive.sum())
    assert live < m0.n
    monkeypatch.setattr(compiled, "LIST_MIN", live + 1)  # the live robots count, not the rows
    assert engine.advance(mixed_model, m0, 2)[0].neighbour_ref is None
    quiet = replace(model, groups=tuple(replace(g, avoidance=None) for g in model.groups))
    assert engine.advance(quiet, s0, 2)[0].neighbour_ref is None
    exact = replace(model, groups=tuple(replace(g, avoidance=replace(g.avoidance, tol=0.0))
                                        for g in model.groups))  # fmt: skip
    assert math.isinf(compiled.kernel_args(exact, s0, 1)[0][6].rc)  # all pairs: no cut-off
    assert engine.advance(exact, s0, 2)[0].neighbour_ref is None


# --- the same bits for any split, any thread count ------------------------------------------------


@pytest.mark.parametrize("name", list(CASES))
def test_any_split_into_advance_calls_is_bitwise_the_same(name):
    model, s0 = setup(name)
    whole, dw = engine.advance(model, s0, 24)
    part = s0
    for k in (5, 1, 11, 7):
        part, dp = engine.advance(model, part, k)
    one = s0
    for _ in range(24):
        one, d1 = engine.step(model, one)
    assert same_bits(whole, part) and same_bits(whole, one)
    assert dw.nearest.tobytes() == dp.nearest.tobytes() == d1.nearest.tobytes()
    assert whole.step == part.step == s0.step + 24
    assert_listed(model, whole)
    fork, _ = engine.advance(model, s0, 9)
    for _ in range(2):  # one state stepped from twice: the same bits both times
        again, _ = engine.advance(model, fork, 15)
        assert same_bits(again, whole)
    # not vacuous: a split that drops the ref between calls adds in another order
    cut = s0
    for k in (5, 1, 11, 7):
        cut, _ = engine.advance(model, replace(cut, neighbour_ref=None), k)
    assert cut.x.tobytes() != whole.x.tobytes()
    assert np.abs(cut.x - whole.x).max() <= TOL_FT


@settings(max_examples=12, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip
@given(calls=st.lists(st.integers(1, 6), min_size=2, max_size=6))
def test_a_random_split_is_bitwise_one_call(calls):
    model, s0 = setup("trucks-2d")
    whole, _ = engine.advance(model, s0, sum(calls))
    part = s0
    for k in calls:
        part, _ = engine.advance(model, part, k)
    assert same_bits(part, whole)


@pytest.mark.parametrize("name", [*CASES, "clusters"])
def test_threads_change_no_bit(name, monkeypatch):
    """The threaded step (``numba.set_num_threads``) against one thread, from no ref, a valid
    ref and a stale one, in one call and split into two."""
    model, s0 = setup(name)
    mid, _ = engine.advance(model, s0, 7)
    stale = mid.neighbour_ref.copy()
    stale[np.flatnonzero(mid.alive)[0], 0] += 3 * model.neighbour_skin
    starts = [replace(mid, neighbour_ref=None), mid, replace(mid, neighbour_ref=stale)]
    serial = [engine.advance(model, s, 12) for s in starts]  # (PARALLEL_MIN: one thread)
    calls = []
    real = threaded.run

    def spy(*args, **kwargs):
        calls.append((args[1], len(args) > 2 and args[2] is not None))
        return real(*args, **kwargs)

    monkeypatch.setattr(compiled, "PARALLEL_MIN", SMALL)
    monkeypatch.setattr(threaded, "run", spy)
    most = numba.config.NUMBA_NUM_THREADS
    try:
        for k in range(1, min(3, most) + 1):
            numba.set_num_threads(k)
            for s, (want, dw) in zip(starts, serial, strict=True):
                got, dg = engine.advance(model, s, 12)
                assert same_bits(got, want), k
                assert dg.nearest.tobytes() == dw.nearest.tobytes(), k
                half, _ = engine.advance(model, s, 5)
                half, _ = engine.advance(model, half, 7)
                assert same_bits(half, want), k
    finally:
        numba.set_num_threads(most)
    if most >= 2:  # the threaded driver ran with the list
        assert (2, True) in calls and all(listing for _, listing in calls), calls
    if name == "clusters":
        assert np.isnan(serial[1][0].neighbour_ref).all()  # hashed: no list kept
    else:
        assert_listed(model, serial[1][0])


# --- what a state's ref may hold -----------------------------------------------------------------


def _after(name, steps=7):
    """The model of case ``name`` and its state after ``steps`` steps, whose ref holds: no
    robot has moved half the skin since the list's build."""
    model, s0 = setup(name)
    mid, _ = engine.advance(model, s0, steps)
    assert_listed(model, mid)
    live = mid.alive
    moved = np.linalg.norm(mid.positions[live] - mid.neighbour_ref[live, : model.dim], axis=1)
    assert moved.max() < verlet.HALF_SKIN * model.neighbour_skin
    return model, mid


@pytest.mark.parametrize("name", ["trucks-2d", "uav-3d"])
def test_a_stale_ref_is_caught_and_the_list_rebuilt(name):
    """A ref row more than half the skin from its robot (the ref moved, or the robot moved
    under a kept ref): the next call builds the list from the positions instead, so it is
    the call from no ref. Moved or nudged (under half the skin) right after the call that
    returned the ref, the same bits as from a copy of that ref."""
    model, mid = _after(name)
    plain = replace(model, neighbour_skin=0.0)
    skin = model.neighbour_skin
    u = int(np.flatnonzero(mid.alive)[len(mid.alive) // 2])
    ref = mid.neighbour_ref.copy()
    ref[u, 0] += 2 * skin
    ref[u, 1] -= 1.5 * skin
    moved_ref = replace(mid, neighbour_ref=ref)
    got, _ = engine.advance(model, moved_ref, 12)
    fresh, _ = engine.advance(model, replace(moved_ref, neighbour_ref=None), 12)
    assert same_bits(got, fresh)
    want, _ = engine.advance(plain, moved_ref, 12)
    assert np.abs(got.x - want.x).max() <= TOL_FT
    for nudge in (2 * skin, 0.1 * skin):
        last, _ = engine.advance(model, mid, 1)  # the call right before may leave its list
        x = last.x.copy()
        x[u, 1] += nudge  # the robot moved (a scatter, an edit), the very ref object kept
        edited = replace(last, x=x)
        got, _ = engine.advance(model, edited, 12)
        cold, _ = engine.advance(model, replace(edited, neighbour_ref=last.neighbour_ref.copy()),
                                 12)  # fmt: skip
        assert same_bits(got, cold), nudge
        fresh, _ = engine.advance(model, replace(edited, neighbour_ref=None), 12)
        if nudge > verlet.HALF_SKIN * skin:
            assert same_bits(got, fresh)
        want, _ = engine.advance(plain, edited, 12)
        assert np.abs(got.x - want.x).max() <= TOL_FT


@pytest.mark.parametrize("name", ["trucks-2d", "mixed-groups"])
def test_an_invalid_ref_is_as_none(name):
    model, mid = _after(name)
    ref = mid.neighbour_ref
    live = np.flatnonzero(mid.alive)
    none, _ = engine.advance(model, replace(mid, neighbour_ref=None), 10)
    valid, _ = engine.advance(model, mid, 10)
    assert valid.x.tobytes() != none.x.tobytes()  # not vacuous: a valid ref is used
    radius = ref.copy()
    radius[:, 3] = np.nextafter(radius[:, 3], np.inf)  # another r_c + skin
    one_radius = ref.copy()
    one_radius[live[-1], 3] += 1.0
    nan_live = ref.copy()
    nan_live[live[0], 1] = np.nan
    bad = {
        "radius": radius,
        "one radius": one_radius,
        "a live row NaN": nan_live,
        "all NaN": np.full_like(ref, np.nan),
        "rows short": ref[:-1],
        "3 columns": ref[:, :3],
        "transposed": np.ascontiguousarray(ref.T),
    }
    for why, r in bad.items():
        got, _ = engine.advance(model, replace(mid, neighbour_ref=r), 10)
        assert same_bits(got, none), why
    if (~mid.alive).any():  # a lost robot's row is never read
        lost_nan = ref.copy()
        lost_nan[~mid.alive] = 7.0
        got, _ = engine.advance(model, replace(mid, neighbour_ref=lost_nan), 10)
        assert same_bits(got, valid)


# --- checkpoints ---------------------------------------------------------------------------------


def test_a_checkpoint_carries_the_ref_and_resumes_bitwise(tmp_path):
    sc = CASES["trucks-2d"]()
    sc["engine"] = {"neighbour_skin": SKINS["trucks-2d"]}
    sim = Simulation(sc)
    sim.step(13)
    entry = ckpt.save(tmp_path, sim)
    with np.load(tmp_path / entry["file"], allow_pickle=False) as z:
        saved = z["neighbour_ref"]
    assert saved.tobytes() == sim.state.neighbour_ref.tobytes()
    sim.step(17)
    back = Simulation(sc)
    ckpt.load(tmp_path, entry, back)
    assert back.state.neighbour_ref.tobytes() == saved.tobytes()
    back.step(17)
    assert same_bits(back.state, sim.state)
    # not vacuous: without the ref the resumed run adds in another order
    bare = Simulation(sc)
    ckpt.load(tmp_path, entry, bare)
    bare.state = replace(bare.state, neighbour_ref=None)
    bare.step(17)
    assert bare.state.x.tobytes() != sim.state.x.tobytes()
    assert np.abs(bare.state.x - sim.state.x).max() <= TOL_FT


def test_a_checkpoint_with_a_ref_of_the_wrong_shape_is_refused(tmp_path):
    sc = CASES["trucks-2d"]()
    sim = Simulation(sc)
    sim.step(3)
    sim.state = replace(sim.state, neighbour_ref=np.zeros((sim.state.n - 1, 4)))
    entry = ckpt.save(tmp_path, sim)
    with pytest.raises(ckpt.CheckpointError, match="neighbour_ref of shape"):
        ckpt.load(tmp_path, entry, Simulation(sc))


def test_a_kept_list_is_not_used_for_a_ref_changed_in_place():
    """The next call keeps the last call's list only for that call's ref with its values: a
    ref made writeable and changed gives the bits of a call from a copy of the changed ref."""
    model, s0 = setup("trucks-2d")
    a, _ = engine.advance(model, s0, 7)
    ref = a.neighbour_ref
    ref.setflags(write=True)  # (the returned copy owns its data: numpy allows it)
    ref[np.flatnonzero(a.alive)[0], 0] += 3 * model.neighbour_skin  # stale: a build from x
    got, _ = engine.advance(model, a, 5)
    want, _ = engine.advance(model, replace(a, neighbour_ref=ref.copy()), 5)
    assert same_bits(got, want)


@pytest.mark.parametrize("skin", [0.0, 1e-9])
def test_no_skin_or_a_vanishing_one_keeps_no_list(skin):
    model, s0 = setup("trucks-2d", skin)
    a, _ = engine.advance(model, s0, 2)
    assert a.neighbour_ref is None


def test_the_model_takes_auto_for_none():
    model, _ = setup("trucks-2d")
    assert replace(model, neighbour_skin="auto").neighbour_skin is None


RUN_TOML = """\
name = "listed"
duration = 0.3
dt = 0.01
record_every = 0.01
seed = 4
[swarm]
count = 400
vehicle = "rc_truck"
spawn = {{ kind = "uniform_disc", radius = {r} }}
[formation]
d_c = {d_c}
[avoidance]
tol = {tol}
[engine]
neighbour_skin = {skin}
[record]
chunk_frames = 4
"""


def test_a_run_interrupted_and_resumed_is_bitwise_the_uninterrupted_run(tmp_path):
    r = rc_default() * math.sqrt(400 / NEIGHBOURS)
    text = RUN_TOML.format(r=r, d_c=0.8 * r, tol=AVOID_TOL, skin=SKINS["trucks-2d"])
    ref = ReferenceRun(tmp_path / "ref", text)
    out = tmp_path / "run"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(run_module, "Recorder", SigintAt({13}))
        with pytest.raises(RunInterrupted):
            run(ref.scenario, out, plots=False)
    m = read_manifest(out)
    assert not m["complete"]
    with np.load(out / m["checkpoint"]["file"], allow_pickle=False) as z:
        nref = z["neighbour_ref"]
    assert nref.shape == (400, 4) and np.isfinite(nref).all()
    run(out=out, resume=True, plots=False)
    ref.assert_same(out, same_chunks=False)


# --- a sparse swarm ------------------------------------------------------------------------------


def test_a_hashed_cell_layout_sweeps_the_cells_and_matches_skin_zero():
    model, s0 = setup("clusters")
    a, da = engine.advance(model, s0, STEPS)
    b, db = engine.advance(replace(model, neighbour_skin=0.0), s0, STEPS)
    assert a.neighbour_ref is not None and np.isnan(a.neighbour_ref).all()  # in no list
    assert np.abs(a.x - b.x).max() <= TOL_FT
    assert np.isfinite(da.nearest).sum() > 500  # the clusters' robots do avoid each other
    both = np.isfinite(db.nearest)
    np.testing.assert_allclose(da.nearest[both], db.nearest[both], rtol=0, atol=TOL_FT)
    part = s0
    for k in (11, 19):
        part, _ = engine.advance(model, part, k)
    assert same_bits(part, a)


def packed(n: int, radius: float, grid: bool = False) -> dict:
    """``n`` trucks within ``radius`` ft of the origin; with ``grid``, beside 4 000 more on a
    grid of 4 ft a side around them (a swarm whose density is far from uniform)."""
    pos = disc(np.random.default_rng(4), n, radius)
    if grid:
        g = np.stack(np.meshgrid(np.arange(80) * 4.0, np.arange(50) * 4.0), -1).reshape(-1, 2)
        pos = np.concatenate([g - [158.0, 98.0], pos])
    return trucks_at(pos, 100.0 if grid else 10.0)


def threads_agree(model, s0, steps):
    """The state after ``steps`` from ``s0`` on one thread, checked bitwise against two and
    three threads (the threaded driver: PARALLEL_MIN lowered)."""
    one, _ = engine.advance(model, s0, steps)
    most = numba.config.NUMBA_NUM_THREADS
    old = compiled.PARALLEL_MIN
    compiled.PARALLEL_MIN = SMALL
    try:
        for k in sorted({2, min(3, most)}):
            numba.set_num_threads(k)
            got, _ = engine.advance(model, s0, steps)
            assert same_bits(got, one), k
    finally:
        numba.set_num_threads(most)
        compiled.PARALLEL_MIN = old
    return one


def test_a_swarm_too_packed_for_a_list_sweeps_its_cells():
    """A swarm with more than CANDIDATES_MAX cell candidates a robot keeps no list (it would
    grow as N²): its step is the step without a list, bit for bit, on one thread and on
    several."""
    sim = Simulation(packed(1000, 1.5), overrides=['engine.backend="numba"'])
    model = replace(sim.model, neighbour_skin=1.0)
    s0 = sim.state
    assert verlet.CANDIDATES_MAX * 2 < s0.n  # every robot within r_c + skin of every other
    a = threads_agree(model, s0, 5)
    b, _ = engine.advance(replace(model, neighbour_skin=0.0), s0, 5)
    assert a.neighbour_ref is not None and np.isnan(a.neighbour_ref).all()  # in no list
    assert same_bits(replace(a, neighbour_ref=None), b)


def test_a_clump_in_a_sparse_swarm_lists_alike_on_any_number_of_threads():
    """4 000 trucks on a grid and 400 in a clump of 1.5 ft: whether the swarm keeps a list is
    decided from all its cells, not per work item, so one, two and three threads agree bit
    for bit (a per-item rule listed on one thread and refused on two)."""
    sim = Simulation(packed(400, 1.5, grid=True), overrides=['engine.backend="numba"'])
    model = replace(sim.model, neighbour_skin=1.0)
    a = threads_agree(model, sim.state, 6)
    assert np.isfinite(a.neighbour_ref[a.alive]).all()  # the swarm does keep a list


# --- the scenario key ----------------------------------------------------------------------------


BASE = {"swarm": {"count": 3, "vehicle": "point"}, "duration": 1.0}


@pytest.mark.parametrize(
    "value, why",
    [
        (-1, 'engine.neighbour_skin = -1: must be a number >= 0 or "auto"'),
        (-0.5, 'engine.neighbour_skin = -0.5: must be a number >= 0 or "auto"'),
        (float("inf"), 'engine.neighbour_skin = inf: must be a finite number or "auto"'),
        ("big", 'engine.neighbour_skin = "big": must be a number or "auto"'),
    ],
)
def test_a_bad_skin_is_one_line_naming_the_key(value, why):
    with pytest.raises(ScenarioError) as info:
        load_scenario({**BASE, "engine": {"neighbour_skin": value}})
    text = str(info.value)
    assert "\n" not in text
    assert text == why


@pytest.mark.parametrize("value, skin", [("auto", None), (0, 0.0), (2.5, 2.5)])
def test_a_skin_loads(value, skin):
    sim = Simulation({**BASE, "engine": {"neighbour_skin": value}})
    assert sim.model.neighbour_skin == skin
    over = Simulation(BASE, overrides=[f"engine.neighbour_skin={value!r}".replace("'", '"')])
    assert over.model.neighbour_skin == skin
    assert Simulation(BASE).model.neighbour_skin is None  # "auto" by default
    with pytest.raises(ValueError, match=r"engine\.neighbour_skin"):
        replace(sim.model, neighbour_skin=-1.0)


@pytest.mark.parametrize("name", CASES)
def test_the_threaded_build_lists_what_the_serial_build_lists(name):
    """The threaded driver lists the cell layers in parts, each into the one partner array
    from a slot of its own: every robot gets the partners the serial build gives it, in its
    order, and the same build positions, its range after the last robot's. A first build
    gives each part the most its candidates can take (a partner array one slot long is
    replaced); the next, with the pairs of each layer it recorded, room for those plus a
    little (the array shrunk to it); where that room is too small (a record of no pairs) the
    part stops and the build is made again with the most room — the same list each time."""
    from concurrent.futures import ThreadPoolExecutor

    from swarmfield.compiled import parts

    model, s0 = setup(name)
    args, _ = compiled.kernel_args(model, s0, 1)
    x0, _, act, group, _, _, tb = args
    rl = list_radius(model, s0)
    X, ids, grp = parts.gather(x0, act, group)
    m = act.size
    ws = parts.new_workspace(m)
    start, partner, ref = parts.new_list(m)
    built = parts.list_rebuild(X, ids, grp, tb, rl, ws, start, partner, ref)
    ok, dense, nx, ny, nz, _, partner, listed = built
    assert ok and dense and listed
    want = [partner[a0:a1].tolist() for a0, a1 in start]
    listed_pairs = sum(len(w) for w in want)

    def check(start2, partner2, ref2):
        assert [partner2[a0:a1].tolist() for a0, a1 in start2] == want
        assert np.array_equal(ref2, ref)
        assert np.all(start2[:, 0] <= start2[:, 1]) and np.all(start2[1:, 0] >= start2[:-1, 1])

    start2, partner2, ref2 = parts.new_list(m)
    last: list = [None, None]
    with ThreadPoolExecutor(max_workers=1) as pool:
        first = threaded._listing(pool, 1, 5, nx, ny, nz, tb, rl, ws, start2,
                                  np.empty(1, verlet.PARTNER), ref2, last)  # fmt: skip
        check(start2, first, ref2)
        assert first.size > 2 * listed_pairs  # the most room: several times the pairs
        layers = nz if tb.dim == 3 else ny
        assert last[0] == (nx, ny, nz) and last[1].size == layers
        assert last[1].sum() == listed_pairs
        again = threaded._listing(pool, 1, 3, nx, ny, nz, tb, rl, ws, start2, first, ref2, last)
        check(start2, again, ref2)
        assert listed_pairs <= again.size < first.size / 2  # the pairs and a little
        kept = threaded._listing(pool, 1, 3, nx, ny, nz, tb, rl, ws, start2, again, ref2, last)
        assert kept is again
        check(start2, kept, ref2)
        last[1] = np.zeros_like(last[1])  # room for no pairs: the parts cannot fit
        retried = threaded._listing(pool, 1, 4, nx, ny, nz, tb, rl, ws, start2, kept, ref2, last)
        check(start2, retried, ref2)
        assert retried.size > 2 * listed_pairs and last[1].sum() == listed_pairs


@pytest.mark.parametrize("name", CASES)
def test_the_list_builds_record_is_a_hint_only(name, monkeypatch):
    """The threaded driver sizes a build's parts from the record of the model's last build
    (kept from call to call); a record of another grid, or of too few pairs, gives the same
    trajectory bit for bit (the parts then get the most room, or stop and are listed again)."""
    monkeypatch.setattr(compiled, "PARALLEL_MIN", SMALL)
    model, s0 = setup(name)
    want, _ = engine.advance(model, s0, 12)
    record = compiled._static(model).list_record
    assert record[0] is not None and record[1].sum() > 0  # kept after the call
    for bogus in ([(1, 1, 1), np.ones(1, dtype=np.int64)], [record[0], 0 * record[1]]):
        fresh = replace(model)
        compiled._static(fresh).list_record[:] = bogus
        got, _ = engine.advance(fresh, s0, 12)
        assert got.x.tobytes() == want.x.tobytes()


def test_a_returned_ref_is_read_only_and_compiles_nothing_twice(monkeypatch):
    """The state's ref is a read-only view (the kept list is only valid while nobody writes
    it), and handing it back never reaches the kernels as a read-only array: numba would
    compile them once more for that type (seconds, on a fresh machine)."""
    from swarmfield.compiled import loop, parts

    model, s0 = setup("trucks-2d")
    a, _ = engine.advance(model, s0, 3)
    with pytest.raises(ValueError, match="read-only"):
        a.neighbour_ref[0, 0] = 0.0
    b, _ = engine.advance(model, a, 3)  # the kept list
    engine.advance(model, a, 2)  # a branch: the list built again from a's ref
    monkeypatch.setattr(compiled, "PARALLEL_MIN", SMALL)
    engine.advance(model, b, 2)
    engine.advance(model, a, 2)
    for fn in (loop.kernel_listed, parts.ref_rows):
        for sig in fn.signatures:
            assert not any("readonly" in str(t) for t in sig), (fn, sig)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), reach=st.floats(0.0, 1.0))
def test_every_pair_within_the_cut_off_is_listed_while_no_robot_moved_half_the_skin(seed, reach):
    """The list's invariant, directly: built at positions P0, it holds every pair within r_c
    at any P1 with every robot within HALF_SKIN·s of where it was (here each moved by up to
    ``reach`` × that, half of them straight at a neighbour)."""
    from swarmfield.compiled import parts

    model, s0 = setup("trucks-2d")
    args, _ = compiled.kernel_args(model, s0, 1)
    x0, _, act, group, _, _, tb = args
    skin = model.neighbour_skin
    X, ids, grp = parts.gather(x0, act, group)
    m = act.size
    ws = parts.new_workspace(m)
    start, partner, ref = parts.new_list(m)
    ok, dense, *_, partner, listed = parts.list_rebuild(
        X, ids, grp, tb, tb.rc + skin, ws, start, partner, ref
    )
    assert ok and dense and listed
    rows = ws.sid
    have = {
        (min(rows[a], rows[s]), max(rows[a], rows[s]))
        for a in range(m)
        for s in partner[start[a, 0] : start[a, 1]]
    }
    rng = np.random.default_rng(seed)
    p0 = X[:, :2]
    step = verlet.HALF_SKIN * skin * reach * (1 - 1e-9)
    move = rng.normal(size=(m, 2))
    near = np.argsort(np.hypot(*(p0[:, None] - p0[None, :]).transpose(2, 0, 1)), axis=1)[:, 1]
    toward = rng.random(m) < 0.5  # half of them head for their nearest neighbour
    move[toward] = p0[near[toward]] - p0[toward]
    move *= step / np.maximum(np.hypot(*move.T), 1e-300)[:, None]
    p1 = p0 + move
    d = np.hypot(*(p1[:, None] - p1[None, :]).transpose(2, 0, 1))
    a_, b_ = np.nonzero(np.triu(d <= tb.rc, 1))
    want = {(min(ids[i], ids[j]), max(ids[i], ids[j])) for i, j in zip(a_, b_, strict=True)}
    assert want <= have, sorted(want - have)[:5]
