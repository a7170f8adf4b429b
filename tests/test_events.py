"""Events: validation, the Simulation API, determinism, recording, and recovery."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
from helpers import min_separation
from numpy.testing import assert_array_equal

from swarmfield import events
from swarmfield.engine import SwarmState
from swarmfield.fields.formation import ring_radius
from swarmfield.recovery import event_kind, recovery_metrics
from swarmfield.run import RunInterrupted, run
from swarmfield.scenario.build import build_formation
from swarmfield.scenario.load import ScenarioError, load_scenario, preset_path, read_file
from swarmfield.simulation import Simulation


def circle(**extra) -> dict:
    """paper-circle as a dict, with ``avoidance.distance = "auto"`` and ``extra`` top-level keys."""
    d = read_file(preset_path("paper-circle"))
    d["avoidance"]["distance"] = "auto"
    d.update(extra)
    return d


def small(**extra) -> dict:
    """Four point robots for a few seconds: fast enough for API tests."""
    d = circle(duration=5.0)
    d["swarm"] = {"count": 4, "vehicle": "point", "spawn": {"radius": 12.0}}
    d["vehicle"] = {}
    d.update(extra)
    return d


#: The acceptance scenario of docs/reconfiguration.md: loss of 2, addition of 3, then d_c 15 ft.
ACCEPTANCE_EVENTS = [
    {"at": 20.0, "remove": [3, 7]},
    {"at": 40.0, "add": {"count": 3, "positions": [[25.0, 0.0], [-25.0, 0.0], [0.0, 25.0]]}},
    {"at": 60.0, "set": {"formation.d_c": 15.0}},
]


# -- validation ---------------------------------------------------------------------------------


def _error(evs: list, **extra) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(circle(events=evs, **extra))
    msg = str(info.value)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize(
    ("evs", "expected"),
    [
        ([{"at": -1.0, "remove": [1]}], "events[0].at = -1.0: must be >= 0"),
        ([{"at": 60.0, "remove": [1]}], "events[0].at = 60.0: must be < duration = 60.0"),
        ([{"at": 5.0, "remove": [10]}], "events[0].remove: unknown robot id 10"),
        (
            [{"at": 5.0, "remove": [2]}, {"at": 6.0, "remove": [2]}],
            "events[1].remove: robot 2 is already removed",
        ),
        ([{"at": 5.0, "remove": [2, 2]}], "listed twice"),
        (
            [{"at": 5.0, "remove": [1]}, {"at": 6.0, "set": {"formation.dc": 15.0}}],
            "events[1].set: unknown key 'formation.dc'; did you mean 'formation.d_c'?",
        ),
        (
            [{"at": 5.0, "set": {"formation.d_c": -1.0}}],
            "events[0].set: formation.d_c = -1.0: must be > 0",
        ),
        (
            [{"at": 5.0, "set": {"formation.circulate": "left"}}],
            "events[0].set: formation.circulate = ",
        ),
        ([{"at": 5.0, "set": {"dt": 0.02}}], "events[0].set: 'dt' cannot change during a run"),
        ([{"at": 5.0, "set": {"formaton.d_c": 1.0}}], "did you mean 'formation'?"),
        ([{"at": 5.0, "set": {"formation.d_c.x": 1.0}}], "formation.d_c is a value"),
        ([{"at": 5.0, "set": {"path.waypoints": [[0, 0], [9, 9]]}}], "path.speed: required"),
        ([{"at": 5.0, "set": {}}], "set is empty"),
        ([{"at": 5.0}], "events[0]: nothing to do"),
        ([{"at": 5.0, "rmove": [1]}], "events[0].rmove: unknown key; did you mean 'remove'?"),
        ([{"at": 5.0, "add": {"count": 2, "positions": [[1, 1]]}}], "events[0].add: count = 2"),
        ([{"at": 5.0, "add": {"positions": [[1, 1]], "spawn": {}}}], "mutually exclusive"),
        ([{"at": 5.0, "scatter": {"radius": 0.0}}], "events[0].scatter.radius = 0.0: must be > 0"),
    ],
)
def test_invalid_events_give_one_line_naming_the_key(evs, expected):
    assert expected in _error(evs)


def test_remove_may_name_robots_added_earlier_in_time_not_in_file_order():
    evs = [
        {"at": 9.0, "remove": [10, 11]},  # listed first, happens after the addition
        {"at": 5.0, "add": {"count": 2, "spawn": {"kind": "ring", "radius": 20.0}}},
    ]
    sc = load_scenario(circle(events=evs))
    sim = Simulation(sc)
    assert [e.at for e in sim.events] == [5.0, 9.0]
    assert "unknown robot id 12" in _error([*evs, {"at": 10.0, "remove": [12]}])


def test_set_is_checked_cumulatively_in_time_order():
    evs = [
        {"at": 5.0, "set": {"path": {"waypoints": [[0, 0], [50, 0]], "speed": 1.0}}},
        {"at": 9.0, "set": {"path.speed": 2.0}},  # valid only because a path exists by then
    ]
    load_scenario(circle(events=evs))
    assert "events[0].set: path.waypoints" in _error([{"at": 5.0, "set": {"path.speed": 2.0}}])


def test_scenario_with_events_round_trips_through_toml(tmp_path):
    import tomli_w

    evs = [*ACCEPTANCE_EVENTS, {"at": 70.0, "scatter": {"radius": 3}}]
    sc = load_scenario(circle(events=evs, duration=80.0))
    p = tmp_path / "s.toml"
    p.write_text(tomli_w.dumps(sc.to_dict()))
    again = load_scenario(p)
    assert again == sc
    assert again.events[2].set == {"formation.d_c": 15.0}


# -- pure state changes -------------------------------------------------------------------------


def _state(n=4) -> SwarmState:
    return SwarmState(
        step=7,
        ids=np.arange(n),
        alive=np.ones(n, bool),
        x=np.arange(n * 4, dtype=float).reshape(n, 4),
        next_id=n,
    )


def test_remove_add_scatter_are_pure_and_keep_rows():
    s = _state()
    r = events.remove_robots(s, [1, 3])
    assert_array_equal(r.alive, [True, False, True, False])
    assert_array_equal(s.alive, True)  # input untouched
    a = events.add_robots(r, np.zeros((2, 4)))
    assert_array_equal(a.ids, [0, 1, 2, 3, 4, 5])
    assert_array_equal(a.alive, [True, False, True, False, True, True])
    assert a.next_id == 6 and a.x.shape == (6, 4)
    assert_array_equal(a.x[:4], s.x)
    g = events.scatter_robots(a, 2.0, np.random.default_rng(0))
    moved = np.hypot(*(g.x[:, :2] - a.x[:, :2]).T)
    assert_array_equal(moved[~a.alive], 0.0)
    assert (moved[a.alive] <= 2.0).all() and (moved[a.alive] > 0).all()
    assert_array_equal(g.x[:, 2:], a.x[:, 2:])
    with pytest.raises(events.EventError, match="robot 1 is already removed"):
        events.remove_robots(a, [1])
    with pytest.raises(events.EventError, match="unknown robot id 9"):
        events.remove_robots(a, [9])


# -- the Simulation API -------------------------------------------------------------------------


def test_api_remove_add_scatter_set_between_steps():
    sim = Simulation(small())
    sim.step(10)
    sim.remove(2)
    frozen = sim.state.x[2].copy()
    new = sim.add([[20.0, 0.0], [-20.0, 0.0]], headings=[0.0, 1.0])
    assert_array_equal(new, [4, 5])
    assert_array_equal(sim.state.ids, np.arange(6))
    assert_array_equal(sim.state.alive, [True, True, False, True, True, True])
    assert_array_equal(sim.state.x[4:, :3], [[20.0, 0.0, 0.0], [-20.0, 0.0, 1.0]])
    sim.add(count=2, spawn={"kind": "ring", "radius": 30.0})
    assert sim.state.n == 8 and sim.state.next_id == 8
    sim.scatter(1.0)
    sim.set({"formation.d_c": 15.0})
    sim.set(**{"formation.circulate": "cw"})
    assert sim.model.formation.d_c == 15.0 and sim.model.formation.circulate == "cw"
    assert sim.params.formation.d_c == 15.0 and sim.scenario.formation.d_c == 10.0
    sim.step(20)
    assert_array_equal(sim.state.x[2], frozen)  # a lost robot stays where it was lost
    kinds = [event_kind(e) for e in sim.history]
    assert kinds == ["remove", "add", "add", "scatter", "set", "set"]
    assert all(e.at == pytest.approx(0.1) for e in sim.history)
    with pytest.raises(events.EventError, match="set: unknown key 'formation.dc'"):
        sim.set({"formation.dc": 1.0})
    with pytest.raises(events.EventError, match="already removed"):
        sim.remove([2])
    with pytest.raises(events.EventError, match="event.add: count = 3"):
        sim.apply(add={"count": 3, "positions": [[0, 0]]})


def test_scheduled_events_equal_events_applied_by_hand():
    """Events from the file, from schedule() and from direct calls give the same run, bit for bit
    (the scatter and the spawn draw from the run's generator)."""
    evs = [
        {"at": 0.5, "remove": [1]},
        {"at": 1.0, "add": {"count": 2, "spawn": {"radius": 20.0}}},
        {"at": 1.5, "scatter": {"radius": 3.0}},
        {"at": 2.0, "set": {"formation.d_c": 12.0}},
    ]
    a = Simulation(small(events=evs))
    a.step(300)
    b = Simulation(small())
    for e in reversed(evs):  # any order: the schedule is kept in time order
        b.schedule(e)
    b.step(300)
    c = Simulation(small())
    c.step(50)
    c.remove([1])
    c.step(50)
    c.add(count=2, spawn={"radius": 20.0})
    c.step(50)
    c.scatter(3.0)
    c.step(50)
    c.set({"formation.d_c": 12.0})
    c.step(100)
    for other in (b, c):
        assert_array_equal(other.state.x, a.state.x)
        assert_array_equal(other.state.alive, a.state.alive)
        assert_array_equal(other.state.ids, a.state.ids)
    with pytest.raises(events.EventError, match="in the past"):
        a.schedule(at=1.0, remove=[0])


def test_events_at_the_same_time_keep_their_order():
    sim = Simulation(small())
    sim.schedule(at=0.5, add={"positions": [[1.0, 1.0]]})
    sim.schedule(at=0.5, remove=[4])  # the robot added by the event before it
    sim.step(60)
    assert_array_equal(sim.state.alive, [True, True, True, True, False])


def test_restore_events_rebuilds_the_model_without_touching_the_state():
    evs = [
        {"at": 0.5, "set": {"formation.d_c": 12.0, "formation.circulate": "cw"}},
        {"at": 1.0, "remove": [0]},
        {"at": 1.5, "set": {"formation.center": [3.0, 4.0]}},
    ]
    a = Simulation(small(events=evs))
    a.step(120)
    b = Simulation(small(events=evs))
    b.state = a.state
    b.rng.bit_generator.state = a.rng.bit_generator.state
    b.restore_events(a.event_index)
    for part in ("formation", "reference", "avoidance", "vehicle", "auto_fraction"):
        assert getattr(b.model, part) == getattr(a.model, part)
    assert b.params == a.params and b.state is a.state
    assert b.event_index == 2 and [e.at for e in b.history] == [0.5, 1.0]
    a.step(200)
    b.step(200)
    assert_array_equal(a.state.x, b.state.x)
    assert b.model.reference.center == (3.0, 4.0)


def test_path_change_keeps_the_centre_continuous_or_starts_the_new_path():
    path = {"waypoints": [[0.0, 0.0], [100.0, 0.0]], "speed": 2.0, "start": 1.0}
    sim = Simulation(small(path=path, duration=30.0))
    sim.step(500)  # t = 5: the centre is at s = 8 ft
    before = sim.reference().center.copy()
    sim.set({"path.speed": 4.0})
    assert_array_equal(sim.reference().center, before)
    sim.step(100)  # one second at the new speed
    assert sim.reference().center[0] == pytest.approx(12.0)
    sim.set({"path.waypoints": [[12.0, 0.0], [12.0, 50.0]], "path.start": 0.5})
    sim.step(100)  # waits 0.5 s, then 0.5 s at 4 ft/s up the new path
    assert sim.reference().center == pytest.approx([12.0, 2.0])
    assert sim.reference().heading == pytest.approx(np.pi / 2)
    sim.set({"attraction.gain": 0.5})  # not a path key: the timing is kept
    assert sim.reference().center == pytest.approx([12.0, 2.0])


def test_formation_change_to_ellipse_and_back():
    sim = Simulation(small())
    sim.set({"formation.beta": 1.0})
    assert sim.model.formation.widths == (3.091, 1.0)
    sim.set({"formation": {"beta": 3.091}})  # nested tables are key paths too
    assert sim.model.formation.widths == (3.091, 3.091)


# -- the avoidance distance follows the count ----------------------------------------------------


def test_auto_distance_is_a_fraction_of_the_even_chord():
    sim = Simulation(circle())
    m = sim.model
    r = ring_radius(m.formation)
    for n in (2, 3, 8, 10, 50):
        assert m.avoidance_distance(n) == pytest.approx(0.95 * 2 * r * np.sin(np.pi / n))
    assert m.avoidance_distance(1) == m.avoidance_distance(2)
    fixed = Simulation(read_file(preset_path("paper-circle"))).model
    assert fixed.avoidance_distance(3) == fixed.avoidance_distance(10) == 6.0


# -- the run: recording and checkpoints --------------------------------------------------------


def test_lost_robots_stay_recorded_and_added_robots_appear_from_arrival(tmp_path):
    evs = [{"at": 1.0, "remove": [0, 2]}, {"at": 2.0, "add": {"positions": [[20.0, 0.0]]}}]
    res = run(small(events=evs, duration=3.0), tmp_path / "r", plots=False)
    traj = res.trajectory()
    lost = traj[traj.robot.isin([0, 2])]
    assert_array_equal(lost.alive, lost.t < 1.0 - 1e-9)
    assert lost.groupby("robot").t.count().tolist() == [31, 31]  # every frame, 0 … 3 s
    frozen = lost[lost.t >= 1.0 - 1e-9].groupby("robot")[["x", "y"]].nunique()
    assert (frozen == 1).all().all()
    new = traj[traj.robot == 4]
    assert new.t.min() == pytest.approx(2.0) and new.alive.all() and len(new) == 11
    ref = res.reference()
    assert ref.set_index("t").alive_count.loc[[0.0, 1.0, 2.0]].tolist() == [4, 2, 3]


def test_resume_after_interrupt_with_events_is_bitwise_equal(tmp_path):
    evs = [
        {"at": 0.5, "add": {"count": 2, "spawn": {"radius": 20.0}}},
        {"at": 1.0, "set": {"formation.d_c": 12.0}},
        {"at": 1.6, "scatter": {"radius": 2.0}},
        {"at": 2.2, "remove": [1]},
    ]
    sc = small(events=evs, duration=3.0, record={"chunk_frames": 5})
    whole = run(sc, tmp_path / "a", plots=False).trajectory()

    def interrupt(t, total):
        if t >= 1.3:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(RunInterrupted):
        run(sc, tmp_path / "b", plots=False, progress=interrupt)
    resumed = run(None, tmp_path / "b", resume=True, plots=False).trajectory()
    assert resumed.equals(whole)


# -- the acceptance scenario of docs/reconfiguration.md -----------------------------------------


@pytest.fixture(scope="module")
def acceptance(tmp_path_factory):
    sc = circle(name="reconfigure-acceptance", duration=80.0, events=ACCEPTANCE_EVENTS)
    res = run(sc, tmp_path_factory.mktemp("acceptance"), plots=False)
    return res, recovery_metrics(res.trajectory(), res.reference(), res.scenario)


def test_acceptance_recovers_after_each_event_within_20_s(acceptance):
    res, m = acceptance
    rec = m["recovery"]["events"]
    assert [e["kind"] for e in rec] == ["remove", "add", "set"]
    assert [e["alive_count"] for e in rec] == [8, 11, 11]
    radius_15 = ring_radius(build_formation(load_scenario(circle(formation={"d_c": 15.0}))))
    assert rec[2]["ring_radius_target_ft"] == pytest.approx(radius_15)
    for e in rec:
        assert e["recovered"] and e["recovery_time_s"] <= 20.0, e
        assert abs(e["final_radius_error_ft"]) < 0.6, e
        assert e["final_gap_ratio"] < 1.5, e
        assert e["min_separation_ft"] > 2.0, e


def test_acceptance_never_closer_than_2_ft_after_the_first_event(acceptance):
    res, _ = acceptance
    traj = res.trajectory()
    live = traj[(traj.t >= 20.0 - 1e-9) & traj.alive]
    worst = min(min_separation(g[["x", "y"]].to_numpy()) for _, g in live.groupby("t", sort=False))
    assert worst > 2.0


def test_a_failing_event_changes_nothing():
    sim = Simulation(small())
    sim.step(5)
    x, rng = sim.state.x.copy(), sim.rng.bit_generator.state
    with pytest.raises(events.EventError, match="formation.d_c"):
        sim.apply(scatter={"radius": 3.0}, set={"formation.d_c": 0.0})
    assert_array_equal(sim.state.x, x)
    assert sim.rng.bit_generator.state == rng and sim.model.formation.d_c == 10.0
    assert sim.history == []
