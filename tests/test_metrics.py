"""Metrics against hand-computed cases (swarmfield.metrics)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from helpers import ellipse_points, recording, ring

from swarmfield import metrics as M
from swarmfield.fields.formation import FormationParams

CIRCLE = FormationParams(
    widths=(3.091, 3.091), d_c=10.0, alpha_out=0.2, alpha_perp=0.001, alpha_in=1
)
ELLIPSE = FormationParams(
    widths=(2.3979, 0.0953), d_c=20.0, alpha_out=0.2, alpha_perp=0.001, alpha_in=30.0
)


@pytest.mark.parametrize("angle", [0.0, 0.4, np.pi / 2, -1.2])
def test_principal_axes_of_points_on_an_ellipse(angle):
    a, b, ang = M.principal_axes(ellipse_points(10.0, 2.0, 12, angle, center=(5.0, -3.0)))
    assert a == pytest.approx(10.0, rel=1e-12)
    assert b == pytest.approx(2.0, rel=1e-12)
    # The long axis is undirected: compare modulo π.
    assert np.cos(2 * (ang - angle)) == pytest.approx(1.0, abs=1e-12)
    assert -np.pi / 2 < ang <= np.pi / 2


def test_principal_axes_degenerate():
    assert M.principal_axes(np.array([[1.0, 2.0]])) == (0.0, 0.0, 0.0)
    a, b, ang = M.principal_axes(np.array([[0.0, 0.0], [0.0, 4.0]]))  # two points: a line
    assert (a, b) == (pytest.approx(2.0 * np.sqrt(2.0)), 0.0)
    assert ang == pytest.approx(np.pi / 2)


@pytest.mark.parametrize(
    ("angle", "expected"), [(0.0, 0.0), (np.pi / 2, 90.0), (-np.pi / 2, 90.0), (2.5, 36.76)]
)
def test_axis_to_track(angle, expected):
    assert M.axis_to_track_deg(angle) == pytest.approx(expected, abs=0.01)


@pytest.mark.parametrize("heading", [0.0, 0.7, -2.0, np.pi])
def test_track_errors_of_a_known_offset(heading):
    center = np.array([3.0, -1.0])
    t = np.array([np.cos(heading), np.sin(heading)])
    n = np.array([-np.sin(heading), np.cos(heading)])
    point = center + 2.5 * t - 1.5 * n  # 2.5 ft ahead, 1.5 ft to the right
    along, cross = M.track_errors(point, center, heading)
    assert along == pytest.approx(2.5, abs=1e-12)
    assert cross == pytest.approx(-1.5, abs=1e-12)


def test_angular_gaps_and_uniformity():
    even = 2 * np.pi * np.arange(10) / 10 + 0.1
    g = M.angular_gaps(even)
    assert g.sum() == pytest.approx(2 * np.pi)
    assert np.allclose(g, np.deg2rad(36.0))
    assert M.gap_uniformity(g) == pytest.approx(0.0, abs=1e-12)
    g2 = M.angular_gaps(np.deg2rad([0.0, 90.0, 180.0]))
    assert np.allclose(np.degrees(g2), [90.0, 90.0, 180.0])
    assert M.gap_uniformity(g2) == pytest.approx(np.std([1, 1, 2]) / np.mean([1, 1, 2]))
    assert M.angular_gaps(np.array([1.0])).size == 0
    assert np.isnan(M.gap_uniformity(np.zeros(0)))


def test_band_fraction_and_tolerance():
    assert M.band_tolerance(5.0) == 0.5
    assert M.band_tolerance(20.0) == pytest.approx(1.0)
    rho = np.array([9.4, 9.6, 10.0, 10.5, 11.0])
    assert M.band_fraction(rho, 10.0, 0.5) == pytest.approx(3 / 5)


def test_obstacle_clearance():
    xy = np.array([[0.0, 0.0], [10.0, 0.0]])
    c = np.array([[3.0, 4.0], [10.0, 1.0]])
    r = np.array([1.0, 0.5])
    assert np.allclose(M.obstacle_clearance(xy, c, r), [4.0, 0.5])
    assert np.all(np.isinf(M.obstacle_clearance(xy, np.zeros((0, 2)), np.zeros(0))))


@pytest.mark.parametrize("alpha", [0.1, -0.3, np.deg2rad(30.0)])
def test_steer_estimate_recovers_a_held_steering_angle(alpha):
    # Exact bicycle arc (eq. 21-23) with alpha held: s = 1.5 ft travelled, d_w = 0.5 ft.
    dw, s, psi0 = 0.5, 1.5, 0.4
    dpsi = s * np.sin(alpha) / dw
    ell = s * np.cos(alpha)
    chord = ell * np.sinc(dpsi / (2 * np.pi))
    x1, y1 = chord * np.cos(psi0 + dpsi / 2), chord * np.sin(psi0 + dpsi / 2)
    est = M.steer_estimate(
        np.array([0.0]), np.array([0.0]), np.array([psi0]), x1, y1, np.array([psi0 + dpsi]), dw
    )
    assert est[0] == pytest.approx(alpha, abs=1e-12)
    assert np.isnan(M.steer_estimate([0.0], [0.0], [0.0], [0.0], [0.0], [0.0], dw)[0])


def test_converge_time_and_time_at():
    t = np.arange(10) * 0.5
    err = np.array([5, 3, 0.1, 2, 0.4, 0.3, 0.2, 0.1, 0.1, 0.05])
    assert M.converge_time(t, err, 0.5) == pytest.approx(2.0)
    assert M.converge_time(t, np.ones(10), 0.5) is None
    assert M.converge_time(t, np.zeros(10), 0.5) == 0.0
    assert M.time_at(t, np.full(10, 0.5)) == pytest.approx(0.5 * 5.0)


def test_frame_metrics_of_a_known_formation():
    # Ten robots on the ellipse band rho = 20 ft (semi-axes 3.99 along x, 20 across), shifted
    # 1 ft left of a path heading +y: the path frame turns x along +y.
    b = 20.0 * np.sqrt(0.0953 / 2.3979)
    local = ellipse_points(b, 20.0, 10)
    heading = np.pi / 2
    center = np.array([5.0, 7.0])
    rot = np.array([[0.0, -1.0], [1.0, 0.0]])
    xy = (local + [0.0, 1.0]) @ rot.T + center
    m = M.frame_metrics(xy, center, heading, ELLIPSE, 20.0, speed=np.full(10, 19.5), max_speed=20)
    assert m["cross_track_ft"] == pytest.approx(1.0, abs=1e-9)
    assert m["along_track_ft"] == pytest.approx(0.0, abs=1e-9)
    assert m["shape_ratio"] == pytest.approx(20.0 / b, rel=1e-9)
    assert m["shape_long_axis_deg"] == pytest.approx(90.0, abs=1e-6)  # across the path
    assert m["speed_limit_fraction"] == 1.0
    assert m["across_width_ft"] == pytest.approx(local[:, 1].max() - local[:, 1].min(), abs=1e-9)


def test_a_round_formation_has_no_long_axis():
    # Evenly on a circle the principal axes are degenerate: an angle there would be noise
    # (paper-circle's ring read 44.9° "from the track"). Slightly elongated, it has one.
    center = np.array([5.0, 7.0])
    ring = ellipse_points(10.0, 10.0, 10) + center
    m = M.frame_metrics(ring, center, 0.0, ELLIPSE, 10.0)
    assert m["shape_ratio"] == pytest.approx(1.0, abs=1e-9)
    assert np.isnan(m["shape_long_axis_deg"])
    oval = ellipse_points(10.0, 12.0, 10) + center
    m = M.frame_metrics(oval, center, 0.0, ELLIPSE, 10.0)
    assert m["shape_long_axis_deg"] == pytest.approx(90.0, abs=1e-6)


def test_frame_metrics_ring():
    th = 2 * np.pi * np.arange(10) / 10
    xy = 10.0 * np.stack([np.cos(th), np.sin(th)], axis=1)
    m = M.frame_metrics(xy, np.zeros(2), 0.0, CIRCLE, 10.0, nearest=np.full(10, 6.18))
    assert m["band_error_rms_ft"] == pytest.approx(0.0, abs=1e-12)
    assert m["band_fraction"] == 1.0
    assert m["angular_gap_cv"] == pytest.approx(0.0, abs=1e-9)
    assert m["center_distance_mean_ft"] == pytest.approx(10.0)
    assert m["shape_ratio"] == pytest.approx(1.0)
    assert m["min_separation_ft"] == pytest.approx(6.18)


def _recording(n_frames=50, dt=0.1, offset=0.5):
    """A ring of 10 robots carried along +x at 2 ft/s, 'offset' ft left of the path."""
    frames = [
        (k * dt, ring(10, 10.0, phase=0.0, center=(2.0 * k * dt, offset))) for k in range(n_frames)
    ]
    traj, ref = recording(frames, center=lambda t: (2.0 * t, 0.0), speed=2.0, nearest=6.18)
    return traj, ref


def test_time_series_and_summary_values():
    traj, ref = _recording()
    limits = M.VehicleLimits(max_speed=20.0, wheelbase=0.5, steer_limit=np.deg2rad(30))
    s = M.time_series(traj, ref, CIRCLE, 10.0, limits=limits)
    assert len(s) == 50
    assert np.allclose(s["cross_track_ft"], 0.5)
    assert np.allclose(s["turn_limit_fraction"], 0.0)  # straight lines: no steering
    m = M.summarize(s, traj, ref, target_radius=10.0, goal=np.array([9.8, 0.0]), limits=limits)
    # Each robot is at (10 cos θ, 10 sin θ + 0.5) from the centre, every frame.
    th = 2 * np.pi * np.arange(10) / 10
    rho = np.hypot(10 * np.cos(th), 10 * np.sin(th) + 0.5)
    bearings = np.sort(np.mod(np.arctan2(10 * np.sin(th) + 0.5, 10 * np.cos(th)), 2 * np.pi))
    gaps = np.degrees(np.diff(np.concatenate([bearings, [bearings[0] + 2 * np.pi]])))
    assert m["ring_radius_target_ft"] == 10.0
    assert m["final_ring_radius_mean_ft"] == pytest.approx(rho.mean(), rel=1e-12)
    assert m["final_ring_radius_std_ft"] == pytest.approx(rho.std(), rel=1e-9)
    assert m["final_band_error_rms_ft"] == pytest.approx(np.sqrt(np.mean((rho - 10) ** 2)))
    assert m["final_angular_gap_min_deg"] == pytest.approx(gaps.min(), rel=1e-9)
    assert m["final_angular_gap_max_deg"] == pytest.approx(gaps.max(), rel=1e-9)
    assert m["final_band_coverage_gap_max_deg"] == pytest.approx(gaps.max(), rel=1e-9)
    assert m["final_band_within_15pct_fraction"] == 1.0
    assert m["final_band_coverage"] == pytest.approx(36.0 / gaps.max(), rel=1e-9)
    assert m["min_separation_ft"] == 6.18 and m["final_min_separation_ft"] == 6.18
    assert m["min_obstacle_clearance_ft"] is None  # clearance null: no obstacles
    assert m["max_speed_ft_s"] == 2.0
    assert m["final_alive_count"] == 10 and m["duration_s"] == pytest.approx(4.9)
    assert m["final_same_circling_direction"] is False  # carried along, not circling
    assert m["band_tol_ft"] == 0.5
    assert m["time_to_converge_s"] == 0.0  # band error 0.35 ft rms <= 0.5 ft from the start
    assert m["converged_cross_track_max_ft"] == pytest.approx(0.5)
    assert m["final_centroid_to_goal_ft"] == pytest.approx(0.5)
    assert m["speed_limit_time_s"] == 0.0
    assert m["steer_limit_time_s"] == 0.0


def test_band_coverage_gap_counts_only_robots_near_the_band():
    # Three robots on the band at 0°, 90°, 180°, a fourth far inside it at 45°.
    xy = np.array([[10.0, 0.0], [0.0, 10.0], [-10.0, 0.0], [3.0, 3.0]])
    m = M.frame_metrics(xy, np.zeros(2), 0.0, CIRCLE, 10.0)
    assert m["band_coverage_gap_max_deg"] == pytest.approx(180.0)
    assert m["band_within_15pct_fraction"] == 0.75
    assert m["angular_gap_min_deg"] == pytest.approx(45.0)  # all four bearings count here
    # 15 % of r*: 11.4 ft is near the band, 11.6 ft is not.
    near = M.frame_metrics(np.array([[11.4, 0.0], [-11.6, 0.0]]), np.zeros(2), 0.0, CIRCLE, 10.0)
    assert near["band_within_15pct_fraction"] == 0.5
    assert near["band_coverage_gap_max_deg"] == 360.0  # fewer than two near the band
    # On an ellipse the gaps are taken where the band is a circle: even in the parameter angle.
    b = 20.0 * np.sqrt(0.0953 / 2.3979)
    even = M.frame_metrics(ellipse_points(b, 20.0, 8), np.zeros(2), 0.0, ELLIPSE, 20.0)
    assert even["band_coverage_gap_max_deg"] == pytest.approx(45.0, abs=1e-9)
    # No band (r* = 0): not measured.
    assert "band_coverage_gap_max_deg" not in M.frame_metrics(xy, np.zeros(2), 0.0, CIRCLE, 0.0)


def test_frame_metrics_skip_null_neighbours_and_clearances():
    xy = ring(3, 10.0)
    nan = np.full(3, np.nan)
    m = M.frame_metrics(xy, np.zeros(2), 0.0, CIRCLE, 10.0, nearest=nan, clearance=nan)
    assert "min_separation_ft" not in m and "min_clearance_ft" not in m
    m = M.frame_metrics(
        xy, np.zeros(2), 0.0, CIRCLE, 10.0, nearest=np.array([np.nan, 4.0, 5.0]), clearance=nan
    )
    assert m["min_separation_ft"] == 4.0


def test_series_follow_a_formation_schedule():
    """A set event at 1 s changes d_c: each frame is measured against the r* then in force."""
    big = FormationParams(
        widths=(3.091, 3.091), d_c=15.0, alpha_out=0.2, alpha_perp=0.001, alpha_in=1
    )
    sched = M.FormationSchedule((-np.inf, 1.0), (CIRCLE, big))
    r0, r1 = sched.targets
    assert r0 == pytest.approx(10.4478, abs=1e-4) and r1 == pytest.approx(15.1837, abs=1e-4)
    frames = [(0.5 * k, ring(6, r0 if 0.5 * k < 1.0 else r1)) for k in range(5)]
    traj, ref = recording(frames)
    s = M.time_series(traj, ref, sched)
    assert s["ring_radius_target_ft"].tolist() == [r0, r0, r1, r1, r1]
    assert np.allclose(s["band_error_rms_ft"], 0.0) and (s["band_fraction"] == 1.0).all()
    assert (
        s["band_tol_ft"].tolist() == [pytest.approx(0.05 * r0)] * 2 + [pytest.approx(0.05 * r1)] * 3
    )
    m = M.summarize(s, traj, ref)
    assert m["ring_radius_target_ft"] == r1 and m["band_tol_ft"] == pytest.approx(0.05 * r1)
    assert m["time_to_converge_s"] == 0.0
    # Against the starting ring only, the same recording looks wrong after 1 s.
    wrong = M.time_series(traj, ref, CIRCLE)
    assert wrong["band_fraction"].tolist() == [1.0, 1.0, 0.0, 0.0, 0.0]


def test_turn_saturation_of_a_truck_circling_at_the_limit():
    # A truck on its minimum circle (R = d_w / tan 30°) at 5 ft/s, recorded every 0.1 s.
    dw, lim, v = 0.5, np.deg2rad(30.0), 5.0
    r = dw / np.tan(lim)
    t = np.arange(30) * 0.1
    ground = v * np.cos(lim)  # eq. (21)-(22): ground speed v cos alpha
    phi = ground * t / r
    traj = pd.DataFrame(
        {
            "t": t,
            "robot": 0,
            "x": r * np.sin(phi),
            "y": r * (1 - np.cos(phi)),
            "heading": np.mod(phi + np.pi, 2 * np.pi) - np.pi,
            "alive": True,
        }
    )
    sat = M.turn_saturation(traj, M.VehicleLimits(wheelbase=dw, steer_limit=lim))
    assert sat is not None and len(sat) == 29
    assert np.all(sat.to_numpy() == 1.0)
    assert M.turn_saturation(traj, M.VehicleLimits(max_speed=20.0)) is None


def test_obstacle_clearance_of_spheres():
    p = np.array([[0.0, 0.0, 5.0], [3.0, 4.0, 0.0]])
    c = np.array([[0.0, 0.0, 0.0]])
    assert np.allclose(M.obstacle_clearance(p, c, np.array([1.0])), [4.0, 4.0])


def test_turn_limit_fraction_counts_every_groups_robots():
    """Two trucks at their steering limit and two points (no such limit): half the swarm."""
    dw, lim, v = 0.5, np.deg2rad(30.0), 5.0
    r = dw / np.tan(lim)
    t = np.arange(30) * 0.1
    phi = v * np.cos(lim) * t / r
    rows = []
    for robot in range(4):
        truck = robot < 2
        rows.append(
            pd.DataFrame(
                {
                    "t": t,
                    "robot": robot,
                    "x": r * np.sin(phi) + 20 * robot if truck else 20.0 * robot + 0 * t,
                    "y": r * (1 - np.cos(phi)) if truck else 0 * t,
                    "heading": np.mod(phi + np.pi, 2 * np.pi) - np.pi if truck else 0 * t,
                    "speed": v,
                    "alive": True,
                    "nearest": np.nan,
                    "clearance": np.nan,
                    "group": "trucks" if truck else "points",
                }
            )
        )
    traj = pd.concat(rows).sort_values(["t", "robot"], kind="stable").reset_index(drop=True)
    ref = pd.DataFrame({"t": t, "center_x": 0.0, "center_y": 0.0, "heading": 0.0})
    limits = {
        "trucks": M.VehicleLimits(max_speed=20.0, wheelbase=dw, steer_limit=lim),
        "points": M.VehicleLimits(max_speed=20.0),
    }
    forms = {"trucks": CIRCLE, "points": CIRCLE}
    s = M.time_series(traj, ref, forms, limits=limits)
    assert s["turn_limit_fraction"].iloc[0] == 0.0  # no interval ends at the first frame
    assert np.all(s["turn_limit_fraction"].iloc[1:] == 0.5)
    trucks = M.group_series(traj, ref, forms, limits=limits)["trucks"]
    assert np.all(trucks["turn_limit_fraction"].iloc[1:] == 1.0)
