"""Recovery metrics: per-frame measures, per-event recovery, and the shipped presets."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from helpers import min_separation, on_tilted_ring, ring

from swarmfield import recovery
from swarmfield.fields.formation import FormationParams, ring_radius
from swarmfield.run import run
from swarmfield.scenario.build import build_formation
from swarmfield.scenario.load import load_scenario, preset_names, preset_path, read_file
from swarmfield.scenario.schema import Event

CIRCLE = FormationParams(
    widths=(3.091, 3.091), d_c=10.0, alpha_out=0.2, alpha_perp=1e-3, alpha_in=1
)
ELLIPSE = FormationParams(widths=(3.091, 1.0), d_c=10.0, alpha_out=0.2, alpha_perp=1e-3, alpha_in=1)


def test_gap_ratio_of_even_and_uneven_rings():
    c = recovery.band_coordinate(ring(10), CIRCLE)
    assert recovery.gap_ratio(c) == pytest.approx(1.0)
    two_lost = np.delete(ring(10), [3, 4], axis=0)  # two neighbours lost: one triple gap
    assert recovery.gap_ratio(recovery.band_coordinate(two_lost, CIRCLE)) == pytest.approx(3.0)
    assert recovery.gap_ratio(np.array([0.1, 0.1, 0.5])) == np.inf
    assert np.isnan(recovery.gap_ratio(np.array([0.2])))


def test_gap_ratio_is_one_for_even_arc_spacing_on_an_ellipse():
    # The band of ELLIPSE: semi-axis r along x (the smaller width) … r·sqrt(1/3.091) along y.
    a, b = 10.0 * np.sqrt(1.0 / 3.091), 10.0  # x has the larger width: the long axis is y
    th = np.linspace(0, 2 * np.pi, 20001)
    pts = np.stack([a * np.cos(th), b * np.sin(th)], axis=1)
    s = np.concatenate([[0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    even = np.interp(np.arange(12) * s[-1] / 12 + 1.0, s, th)
    xy = np.stack([a * np.cos(even), b * np.sin(even)], axis=1)
    assert recovery.gap_ratio(recovery.band_coordinate(xy, ELLIPSE)) == pytest.approx(1.0, abs=2e-3)
    # Plain bearings would call this spacing uneven by about the axis ratio.
    bearings = np.sort(np.mod(np.arctan2(xy[:, 1], xy[:, 0]), 2 * np.pi))
    gaps = np.diff(np.concatenate([bearings, [bearings[0] + 2 * np.pi]]))
    assert gaps.max() / gaps.min() > 1.5


def test_a_euclidean_band_is_a_circle_whatever_the_widths():
    """With ``radius = "euclidean"`` the band is the circle |Δ| = r*: even bearings are even
    (the widths' scaling would call this spacing uneven; it did before this was fixed)."""
    euclid = replace(ELLIPSE, radius="euclidean")
    assert recovery.gap_ratio(recovery.band_coordinate(ring(12), euclid)) == pytest.approx(1.0)
    assert recovery.gap_ratio(recovery.band_coordinate(ring(12), ELLIPSE)) > 1.5


def test_a_tilted_ring_is_measured_in_its_plane():
    tilted = FormationParams(widths=(3.091, 3.091, 3.091), plane_normal=(1.0, 0.0, 1.0))
    r = ring_radius(tilted)
    p = on_tilted_ring(8, r, tilted.plane_normal)
    m = recovery.frame_recovery(p, np.zeros(3), 0.0, tilted, r)
    assert m["band_error_ft"] == pytest.approx(0.0, abs=1e-9)
    assert m["gap_ratio"] == pytest.approx(1.0, abs=1e-9)
    assert m["min_separation_ft"] == pytest.approx(2 * r * np.sin(np.pi / 8))
    flat = FormationParams()  # the same points against a flat ring: off the band, uneven
    off = recovery.frame_recovery(p[:, :2], np.zeros(2), 0.0, flat, r)
    assert off["band_error_ft"] > 1.0 and off["gap_ratio"] > 1.3


def test_frame_recovery_of_two_groups_on_two_rings():
    outer = FormationParams(d_c=16.0)
    r1, r2 = ring_radius(CIRCLE), ring_radius(outer)
    xy = np.vstack([ring(4, r1), ring(4, r2, phase=0.3 + np.pi / 4)])
    g = np.array([0] * 4 + [1] * 4)
    m = recovery.frame_recovery(xy, np.zeros(2), 0.0, [CIRCLE, outer], [r1, r2], g)
    assert m["band_error_ft"] == pytest.approx(0.0, abs=1e-9)
    assert m["radius_error_ft"] == pytest.approx(0.0, abs=1e-9)
    assert m["gap_ratio"] == pytest.approx(1.0, abs=1e-9)  # interleaved: 8 even bearings
    one = recovery.frame_recovery(xy, np.zeros(2), 0.0, CIRCLE, r1)
    assert one["band_error_ft"] == pytest.approx((r2 - r1) / np.sqrt(2))


def test_min_separation_matches_all_pairs():
    xy = np.random.default_rng(3).normal(size=(40, 2)) * 10
    assert recovery.min_separation(xy) == pytest.approx(min_separation(xy))
    assert recovery.min_separation(xy[:1]) == np.inf


def test_frame_recovery_band_error_and_gaps():
    m = recovery.frame_recovery(ring(8, r=11.0), np.zeros(2), 0.0, CIRCLE, 10.0)
    assert m["band_error_ft"] == pytest.approx(1.0)
    assert m["radius_mean_ft"] == pytest.approx(11.0)
    assert m["gap_ratio"] == pytest.approx(1.0)
    assert m["min_separation_ft"] == pytest.approx(2 * 11 * np.sin(np.pi / 8))


def _recording(frames: list[np.ndarray], ids: list[np.ndarray], alive: list[np.ndarray], dt=0.5):
    rows, refs = [], []
    for k, (xy, i, a) in enumerate(zip(frames, ids, alive, strict=True)):
        t = k * dt
        rows.append(pd.DataFrame({"t": t, "robot": i, "x": xy[:, 0], "y": xy[:, 1], "alive": a}))
        refs.append({"t": t, "center_x": 0.0, "center_y": 0.0, "heading": 0.0})
    return pd.concat(rows, ignore_index=True), pd.DataFrame(refs)


def test_recovery_of_a_synthetic_loss():
    """Ten on the ring, two lost at 1 s (a 3-gap hole), re-spaced by 2.5 s."""
    sc = load_scenario({**read_file(preset_path("paper-circle")), "duration": 10.0})
    sc = sc.model_copy(update={"events": [Event(at=1.0, remove=[3, 4])]})
    r = ring_radius(build_formation(sc))
    full = ring(10, r)
    ids = np.arange(10)
    lost = np.ones(10, bool)
    lost[[3, 4]] = False
    frames, alive = [], []
    for k in range(11):  # t = 0 … 5 s
        t = 0.5 * k
        if t < 1.0:
            frames.append(full), alive.append(np.ones(10, bool))
        else:
            xy = full.copy()
            w = min(1.0, (t - 1.0) / 1.5)  # blend from the holed ring to an even 8-ring
            xy[lost] = (1 - w) * full[lost] + w * ring(8, r)
            xy[lost] *= r / np.hypot(*xy[lost].T)[:, None]
            frames.append(xy), alive.append(lost)
    traj, ref = _recording(frames, [ids] * 11, alive)
    m = recovery.recovery_metrics(traj, ref, sc, r)["recovery"]
    (e,) = m["events"]
    assert e["kind"] == "remove" and e["at_s"] == 1.0 and e["alive_count"] == 8
    assert e["peak_gap_ratio"] == pytest.approx(3.0)
    assert e["recovered"]
    assert 1.0 <= e["recovery_time_s"] <= 1.5
    assert e["final_gap_ratio"] == pytest.approx(1.0, abs=1e-6)
    assert e["peak_band_error_ft"] == pytest.approx(0.0, abs=1e-9)
    assert m["all_recovered"] and m["max_recovery_time_s"] == e["recovery_time_s"]
    # A formation that never settles is reported as not recovered.
    traj2, _ = _recording([full] * 2 + [full * 1.2] * 9, [ids] * 11, [np.ones(10, bool)] * 11)
    e2 = recovery.recovery_metrics(traj2, ref, sc, r)["recovery"]["events"][0]
    assert not e2["recovered"] and e2["recovery_time_s"] is None


def test_no_events_no_recovery_entry():
    sc = load_scenario("paper-circle")
    assert recovery.recovery_metrics(pd.DataFrame(), pd.DataFrame(), sc, 10.45) == {}
    assert recovery.event_times(sc) == []


def test_event_times_are_the_steps_they_are_applied_at():
    d = read_file(preset_path("paper-circle"))
    sc = load_scenario({**d, "events": [{"at": 2.005, "scatter": {"radius": 1}}]})
    assert recovery.event_times(sc) == [pytest.approx(2.01)]


# -- every reconfigure preset recovers after every event ----------------------------------------

RECONFIGURE = sorted(n for n in preset_names() if n.startswith("reconfigure-"))


def test_the_five_presets_are_shipped():
    assert RECONFIGURE == [
        "reconfigure-add",
        "reconfigure-loss",
        "reconfigure-resize",
        "reconfigure-scatter",
        "reconfigure-shape",
    ]


@pytest.mark.parametrize("name", RECONFIGURE)
def test_reconfigure_preset_recovers_after_each_event(name, tmp_path):
    sc = load_scenario(name)
    assert sc.avoidance.distance == "auto" and sc.events
    res = run(sc, tmp_path / name, plots=False)
    m = recovery.recovery_metrics(res.trajectory(), res.reference(), res.scenario, res.ring_radius)
    rec = m["recovery"]
    assert len(rec["events"]) == len(sc.events)
    for e in rec["events"]:
        assert e["recovered"], (name, e)
        assert e["recovery_time_s"] <= 20.0, (name, e)
        assert e["final_gap_ratio"] < 1.5 and abs(e["final_radius_error_ft"]) < 0.6, (name, e)
        if e["kind"] != "scatter":  # a scatter may drop two robots close together by chance
            assert e["min_separation_ft"] > 2.0, (name, e)
