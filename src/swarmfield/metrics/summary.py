"""The numbers of ``metrics.json``: :func:`summarize` reduces a series and a trajectory."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from swarmfield.metrics.band import band_tolerance
from swarmfield.metrics.decentralised import estimate_summary
from swarmfield.metrics.frame import VehicleLimits, converge_time, time_at
from swarmfield.metrics.phases import phase_summary
from swarmfield.metrics.series import per_robot_window
from swarmfield.metrics.window import _opt, _reduce


def convergence(
    series: pd.DataFrame, target_radius: float | None = None, window: float = 10.0
) -> float | None:
    """Time to converge (s): from when the formation stays settled to the end of the run.

    With a band (r* > 0 at the end): band_error_rms_ft ≤ :func:`band_tolerance` of the r* in
    force at each frame (the series' ``band_tol_ft``; ``target_radius`` for a series without
    it). Without one (no limiting functions): the mean formation radius stays within
    max(0.5 ft, 10 %) of its mean over the final ``window`` s.
    """
    if series.empty or "radius_mean_ft" not in series:
        return None
    t = series.index.to_numpy(dtype=np.float64)
    if "ring_radius_target_ft" in series:
        target = series["ring_radius_target_ft"].to_numpy(dtype=np.float64)
    else:
        target = np.full(t.size, float(target_radius or 0.0))
    if target[-1] > 0:
        err = series["band_error_rms_ft"].to_numpy(dtype=np.float64)
        if "band_tol_ft" in series:
            tol = series["band_tol_ft"].to_numpy(dtype=np.float64)
        else:
            tol = np.array([band_tolerance(r) if r > 0 else np.nan for r in target])
        with np.errstate(invalid="ignore"):
            return converge_time(t, err - tol, 0.0)
    r = series["radius_mean_ft"].to_numpy()
    final = float(np.mean(r[t >= t[-1] - window - 1e-9]))
    return converge_time(t, np.abs(r - final), max(0.5, 0.1 * final))


def summarize(
    series: pd.DataFrame,
    traj: pd.DataFrame,
    ref: pd.DataFrame,
    *,
    target_radius: float | None = None,
    window: float = 10.0,
    goal: np.ndarray | None = None,
    limits: VehicleLimits | None = None,
) -> dict[str, Any]:
    """The numbers of ``metrics.json``: the final ``window`` s and extremes over the run.

    Every band number is measured against the formation in force at each frame (the series'
    ``ring_radius_target_ft``); ``ring_radius_target_ft`` and ``band_tol_ft`` of the summary
    are those of the formation in force at the end (``target_radius`` for a series without
    that column). ``goal`` (the last waypoint, ft) adds ``final_centroid_to_goal_ft``;
    ``limits`` adds the time at the speed and steering limits (None where the vehicle has no
    such limit). A reference that moves part of the time adds ``phases`` and the
    ``still_*`` / ``moving_*`` keys (:func:`phase_summary`); a series with the robots'
    centre-estimate errors the ``*center_estimate*`` keys (:func:`estimate_summary`).
    """
    if not series.empty and "ring_radius_target_ft" in series:
        target_radius = float(series["ring_radius_target_ft"].iloc[-1])
    target_radius = float(target_radius or 0.0)
    out: dict[str, Any] = {"ring_radius_target_ft": target_radius, "final_window_s": window}
    if series.empty:
        return out
    t_end = float(series.index.max())
    t0 = max(float(series.index.min()), t_end - window)
    fin = series[series.index >= t0 - 1e-9]
    out.update(_reduce(fin))
    # None: never measured (no neighbour within the cut-off in any frame, no obstacle).
    out.setdefault("final_min_separation_ft", None)
    out["min_separation_ft"] = None
    out["min_obstacle_clearance_ft"] = None
    if "min_separation_ft" in series:
        out["min_separation_ft"] = _opt(series["min_separation_ft"].min())
    if "min_separation_avoid_ratio" in series:
        out["min_separation_avoid_ratio"] = _opt(series["min_separation_avoid_ratio"].min())
    if "min_clearance_ft" in series:
        out["min_obstacle_clearance_ft"] = _opt(series["min_clearance_ft"].min())
    if "speed_max_ft_s" in series:
        out["max_speed_ft_s"] = float(series["speed_max_ft_s"].max())
    pr = per_robot_window(traj, ref, t0)
    if not pr.empty:
        rates = pr["angular_rate_rad_s"].to_numpy()
        out["final_radius_range_max_ft"] = float(pr["radius_range_ft"].max())
        out["final_angular_rate_min_rad_s"] = float(rates.min())
        out["final_angular_rate_max_rad_s"] = float(rates.max())
        out["final_same_circling_direction"] = bool((rates > 0).all() or (rates < 0).all())
    out["final_alive_count"] = int(series["alive_count"].iloc[-1])
    out["duration_s"] = t_end
    out.update(_shape_summary(series, fin, target_radius, window))
    out.update(_coverage_summary(fin, target_radius))
    out.update(_end_summary(traj, ref, goal))
    out.update(_limit_summary(series, limits))
    out.update(phase_summary(series, ref, window))
    out.update(estimate_summary(series, window))
    return out


#: Final-window means of the shape and band columns: (column, how, name after ``final_``).
_FINAL_KEYS = (
    ("band_fraction", "mean", "band_fraction"),
    ("angular_gap_cv", "mean", "angular_gap_cv"),
    ("center_distance_mean_ft", "mean", "center_distance_mean_ft"),
    ("shape_ratio", "mean", "shape_ratio"),
    ("shape_long_axis_deg", "mean", "shape_long_axis_deg"),
    ("shape_major_ft", "mean", "shape_major_ft"),
    ("shape_minor_ft", "mean", "shape_minor_ft"),
    ("along_track_ft", "mean", "along_track_ft"),
    ("across_width_ft", "mean", "across_width_ft"),
    ("vertical_offset_ft", "mean", "vertical_offset_ft"),
)
#: After convergence: (column, how, name after ``converged_``).
_CONVERGED_KEYS = (
    ("band_error_max_ft", "max", "band_error_max_ft"),
    ("plane_offset_max_ft", "max", "plane_offset_max_ft"),
    ("min_separation_ft", "min", "min_separation_ft"),
    ("min_separation_avoid_ratio", "min", "min_separation_avoid_ratio"),
)


def _shape_summary(
    series: pd.DataFrame, fin: pd.DataFrame, target_radius: float, window: float
) -> dict[str, Any]:
    """Band, gap, path-tracking and shape numbers: final window and after convergence."""
    out: dict[str, Any] = {}
    if target_radius > 0:
        out["band_tol_ft"] = band_tolerance(target_radius)
        if "band_tol_ft" in fin and np.isfinite(fin["band_tol_ft"].iloc[-1]):
            out["band_tol_ft"] = float(fin["band_tol_ft"].iloc[-1])
    out.update(_reduce(fin, _FINAL_KEYS))
    if "cross_track_ft" in fin:
        out["final_cross_track_max_ft"] = _opt(fin["cross_track_ft"].abs().max())
    tc = convergence(series, target_radius, window)
    out["time_to_converge_s"] = tc
    if tc is not None:
        after = series[series.index >= tc - 1e-9]
        out["converged_cross_track_max_ft"] = _opt(after["cross_track_ft"].abs().max())
        out["converged_across_width_min_ft"] = _opt(after["across_width_ft"].min())
        if "shape_ratio" in after:
            out["converged_shape_ratio_min"] = _opt(after["shape_ratio"].min())
            out["converged_long_axis_deg_mean"] = _opt(after["shape_long_axis_deg"].mean())
        out["converged_center_distance_mean_ft"] = _opt(after["center_distance_mean_ft"].mean())
        out.update(_reduce(after, _CONVERGED_KEYS, prefix="converged_"))
    return out


def _coverage_summary(fin: pd.DataFrame, target_radius: float) -> dict[str, Any]:
    """How evenly the band is covered over the final window (None without a band)."""
    keys = ("final_band_coverage_gap_max_deg", "final_band_within_15pct_fraction")
    out: dict[str, Any] = {k: None for k in (*keys, "final_band_coverage")}
    if not target_radius > 0 or "band_coverage_gap_max_deg" not in fin:
        return out
    gap = _opt(fin["band_coverage_gap_max_deg"].max())
    out[keys[0]] = gap
    out[keys[1]] = _opt(fin["band_within_15pct_fraction"].min())
    n = int(fin["alive_count"].iloc[-1])
    if gap is not None and gap > 0 and n > 0:
        out["final_band_coverage"] = (360.0 / n) / gap
    return out


def _end_summary(traj: pd.DataFrame, ref: pd.DataFrame, goal: np.ndarray | None) -> dict[str, Any]:
    """Where the swarm ends: its centroid against the last reference centre and the goal."""
    if traj.empty or ref.empty:
        return {}
    last = traj[traj["t"] == traj["t"].max()]
    last = last[last["alive"].astype(bool)]
    if last.empty:
        return {}
    cols = ["x", "y", "z"] if "z" in last else ["x", "y"]
    c = last[cols].mean().to_numpy(dtype=np.float64)
    r = ref.iloc[-1]
    center = np.array([r["center_x"], r["center_y"], r.get("center_z", 0.0)])[: len(cols)]
    out: dict[str, Any] = {"final_centroid_to_center_ft": float(np.linalg.norm(c - center))}
    if goal is not None:
        g = np.zeros(len(cols))
        gv = np.asarray(goal, dtype=np.float64).reshape(-1)[: len(cols)]
        g[: gv.size] = gv
        out["final_centroid_to_goal_ft"] = float(np.linalg.norm(c - g))
    return out


def _limit_summary(series: pd.DataFrame, limits: Any) -> dict[str, Any]:
    """Robot-averaged time (s) at the speed and steering limits."""
    if limits is None:
        return {}
    t = series.index.to_numpy(dtype=np.float64)
    out: dict[str, Any] = {"speed_limit_time_s": None, "steer_limit_time_s": None}
    if "speed_limit_fraction" in series:
        out["speed_limit_time_s"] = time_at(t, series["speed_limit_fraction"].to_numpy())
    if "turn_limit_fraction" in series:
        out["steer_limit_time_s"] = time_at(t, series["turn_limit_fraction"].to_numpy())
    return out
