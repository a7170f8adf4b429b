"""One recorded instant: the building blocks (gaps, shape, tracking, steering, convergence)
and :func:`frame_metrics`, the metrics of the live robots at one instant."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from swarmfield.fields.formation import (
    FormationParams,
)
from swarmfield.metrics.band import _per_group, band_geometry, band_tolerance

#: Speed within this fraction of ``max_speed`` counts as "at the speed limit".
SPEED_LIMIT_TOL = 0.05
#: A steering estimate within this angle (rad, 1°) of the limit counts as "at the limit".
STEER_LIMIT_TOL = float(np.deg2rad(1.0))
#: "Near the band" for the coverage metric: |ρ − r*| ≤ this fraction of r*.
COVERAGE_TOL = 0.15
#: The long axis of the robots' spread has a direction only if the spread is elongated: its
#: semi-axes' ratio at least this (below it ``shape_long_axis_deg`` is NaN: a ring's principal
#: axes are set by where its few robots happen to be).
ELONGATED_RATIO = 1.1


@dataclass(frozen=True, slots=True)
class VehicleLimits:
    """The limits a vehicle saturates at (None where the model has no such limit).

    ``max_speed`` ft/s (eq. 24); ``wheelbase`` d_w ft and ``steer_limit`` rad (RC truck,
    eq. 21–23, ±30°); ``max_turn_rate`` rad/s (unicycle).
    """

    max_speed: float | None = None
    wheelbase: float | None = None
    steer_limit: float | None = None
    max_turn_rate: float | None = None


# -- pure building blocks ------------------------------------------------------------------------


def angular_gaps(angles: np.ndarray) -> np.ndarray:
    """Gaps (rad) between consecutive bearings around the circle; sums to 2π. Empty for n < 2."""
    a = np.sort(np.mod(np.asarray(angles, dtype=np.float64), 2.0 * np.pi))
    if a.size < 2:
        return np.zeros(0)
    return np.diff(np.concatenate([a, [a[0] + 2.0 * np.pi]]))


def gap_uniformity(gaps: np.ndarray) -> float:
    """Coefficient of variation (std/mean) of angular gaps: 0 for even spacing, nan if empty."""
    g = np.asarray(gaps, dtype=np.float64)
    if g.size == 0:
        return float("nan")
    return float(g.std() / g.mean())


def principal_axes(xy: np.ndarray) -> tuple[float, float, float]:
    """Semi-axes a ≥ b (ft) and long-axis angle (rad, in (−π/2, π/2]) of points (n, 2).

    a = √(2λ₁), b = √(2λ₂) with λ the eigenvalues of the points' (population) covariance: for
    n ≥ 3 points evenly spaced in the parameter angle of an ellipse these are exactly its
    semi-axes, and for any set they measure its spread along its principal directions.
    """
    p = np.asarray(xy, dtype=np.float64)
    if p.shape[0] < 2:
        return 0.0, 0.0, 0.0
    q = p - p.mean(axis=0)
    cov = q.T @ q / p.shape[0]
    lam, vec = np.linalg.eigh(cov)  # ascending
    lam = np.maximum(lam, 0.0)
    v = vec[:, 1]
    angle = float(np.arctan2(v[1], v[0]))
    if angle <= -np.pi / 2:
        angle += np.pi
    elif angle > np.pi / 2:
        angle -= np.pi
    return float(np.sqrt(2.0 * lam[1])), float(np.sqrt(2.0 * lam[0])), angle


def axis_to_track_deg(angle: float) -> float:
    """Angle (deg, 0–90) between an undirected axis at ``angle`` rad and the frame's x axis.

    In the path frame 0° is along track and 90° across track (line abreast).
    """
    a = abs(np.degrees(angle)) % 180.0
    return float(min(a, 180.0 - a))


def track_errors(point: np.ndarray, center: np.ndarray, heading: float) -> tuple[float, float]:
    """(along, cross) offset (ft) of ``point`` from ``center`` in the frame turned by
    ``heading`` rad: along is ahead-positive, cross left-positive.

    With the reference's centre (on the path) and heading (the segment's direction), ``cross``
    is the cross-track error to the path and ``along`` the along-track error to the centre.
    """
    d = np.asarray(point, dtype=np.float64)[:2] - np.asarray(center, dtype=np.float64)[:2]
    c, s = np.cos(heading), np.sin(heading)
    return float(c * d[0] + s * d[1]), float(-s * d[0] + c * d[1])


def band_coverage_gap(
    scaled: np.ndarray, rho: np.ndarray, target_radius: float
) -> tuple[float, float]:
    """Largest angular gap (deg) about the centre between consecutive robots near the band,
    and the fraction of robots near it.

    ``scaled`` (n, 2) are offsets in the coordinates where the band is a circle
    (:func:`band_scale`), ``rho`` their formation radii; "near" is |ρ − r*| ≤
    :data:`COVERAGE_TOL`·r*. The gap is 360° with fewer than two robots near the band.
    """
    r = np.asarray(rho, dtype=np.float64)
    if r.size == 0 or not target_radius > 0:
        return float("nan"), float("nan")
    near = np.abs(r - target_radius) <= COVERAGE_TOL * target_radius
    p = np.asarray(scaled, dtype=np.float64)[near]
    gaps = angular_gaps(np.arctan2(p[:, 1], p[:, 0]))
    gap = float(np.degrees(gaps.max())) if gaps.size else 360.0
    return gap, float(np.mean(near))


def band_fraction(rho: np.ndarray, target_radius: float, tol: float) -> float:
    """Fraction of robots whose formation radius is within ``tol`` ft of the band."""
    r = np.asarray(rho, dtype=np.float64)
    if r.size == 0:
        return float("nan")
    return float(np.mean(np.abs(r - target_radius) <= tol))


def obstacle_clearance(xy: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Each robot's least clearance (ft) to an obstacle surface, |p − c| − R (inf if none;
    the recorded ``clearance`` column stores that as null). Points (n, d) and centres (m, d),
    d = 2 (discs) or 3 (spheres)."""
    p = np.asarray(xy, dtype=np.float64)
    d = p.shape[-1] if p.ndim == 2 else 2
    p = p.reshape(-1, d)
    c = np.asarray(centers, dtype=np.float64).reshape(-1, d)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if c.shape[0] == 0:
        return np.full(p.shape[0], np.inf)
    dist = np.sqrt(((p[:, None, :] - c[None, :, :]) ** 2).sum(axis=2)) - r[None, :]
    return dist.min(axis=1)


def steer_estimate(
    x0: np.ndarray,
    y0: np.ndarray,
    h0: np.ndarray,
    x1: np.ndarray,
    y1: np.ndarray,
    h1: np.ndarray,
    wheelbase: float,
) -> np.ndarray:
    """Mean steering angle (rad) of a bicycle between two recorded poses (eq. 21–23).

    With α held, Δψ = s·sin α/d_w and the ground distance is ℓ = s·cos α, so the curvature
    Δψ/ℓ = tan α / d_w; ℓ is recovered from the chord c as c / sinc(Δψ/2) (exact on an arc).
    Returns atan(d_w·Δψ/ℓ), nan where the robot hardly moved (ℓ < 1e-6 ft). Where α varied
    between the frames this is a mean, so |estimate| ≈ limit means saturated throughout.
    """
    dpsi = np.mod(np.asarray(h1) - np.asarray(h0) + np.pi, 2.0 * np.pi) - np.pi
    chord = np.hypot(np.asarray(x1) - np.asarray(x0), np.asarray(y1) - np.asarray(y0))
    ell = chord / np.sinc(dpsi / (2.0 * np.pi))
    with np.errstate(divide="ignore", invalid="ignore"):
        est = np.arctan(wheelbase * dpsi / ell)
    return np.where(ell > 1e-6, est, np.nan)


def converge_time(t: np.ndarray, err: np.ndarray, tol: float) -> float | None:
    """First time (s) from which ``err`` stays ≤ ``tol`` to the end; None if it never does."""
    tt = np.asarray(t, dtype=np.float64)
    e = np.asarray(err, dtype=np.float64)
    if tt.size == 0:
        return None
    ok = np.isfinite(e) & (e <= tol)
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(tt[0] if bad.size == 0 else tt[bad[-1] + 1])


def time_at(t: np.ndarray, fraction: np.ndarray) -> float:
    """Robot-averaged time (s) spent in a state, from the per-frame fraction of robots in it.

    Each frame stands for the interval up to the next frame (the last one for the mean step).
    """
    tt = np.asarray(t, dtype=np.float64)
    f = np.nan_to_num(np.asarray(fraction, dtype=np.float64))
    if tt.size < 2:
        return 0.0
    dt = np.diff(tt)
    dt = np.append(dt, dt.mean())
    return float(np.sum(f * dt))


def nn_distances(positions: np.ndarray) -> np.ndarray:
    """Each point's distance (ft) to its nearest other point (n,); empty for n < 2."""
    p = np.asarray(positions, dtype=np.float64)
    if p.shape[0] < 2:
        return np.zeros(0)
    d, _ = cKDTree(p).query(p, k=2)
    return d[:, 1]


# -- one frame ---------------------------------------------------------------------------------


def frame_metrics(
    xy: np.ndarray,
    center: np.ndarray,
    heading: float,
    params: FormationParams | Sequence[FormationParams],
    target_radius: float | Sequence[float],
    *,
    nearest: np.ndarray | None = None,
    clearance: np.ndarray | None = None,
    speed: np.ndarray | None = None,
    max_speed: float | np.ndarray | None = None,
    group: np.ndarray | None = None,
    avoid_distance: float | np.ndarray | None = None,
) -> dict[str, float]:
    """Metrics of one instant for the live robots at ``xy`` (n, d) ft (d = 2 or 3), against
    the formation ``params`` with band radius ``target_radius`` ft (0: no band), or against
    one formation and radius per group, robot i's given by ``group[i]``.

    ``nearest`` and ``clearance`` may hold NaN (null: no neighbour within the cut-off, no
    obstacle); their minima skip it and are left out when nothing is finite. ``max_speed``
    (ft/s) and ``avoid_distance`` (ft, the D robot i's avoidance uses) are one value or one
    per robot. A 3D ring adds ``plane_offset_*``; a shell ``nn_distance_*`` (its robots'
    nearest-neighbour distances) in place of the bearings, gaps and shape.
    """
    forms, targets = _per_group(params, target_radius)
    p = np.asarray(xy, dtype=np.float64)
    n = p.shape[0]
    g = np.zeros(n, np.int64) if group is None else np.asarray(group, dtype=np.int64)
    pool = targets[g] if n else targets
    same = bool(np.all(targets == targets[0]))
    target = float(targets[0]) if same or n == 0 else float(pool.mean())
    out: dict[str, float] = {"alive_count": float(n), "ring_radius_target_ft": target}
    banded = pool[pool > 0]
    if banded.size:
        out["band_tol_ft"] = band_tolerance(float(banded.min()))
    if n == 0:
        return out
    geo = band_geometry(p, center, heading, forms, targets, g)
    local, rho, tgt = geo.local, geo.rho, geo.target
    err = rho - tgt
    out["radius_mean_ft"] = float(rho.mean())
    out["radius_std_ft"] = float(rho.std())
    out["band_error_rms_ft"] = float(np.sqrt(np.mean(err**2)))
    out["band_error_max_ft"] = float(np.abs(err).max())
    out["radius_error_mean_ft"] = float(err.mean())
    has_band = tgt > 0
    if has_band.any():
        tol = np.maximum(0.5, 0.05 * tgt[has_band])  # band_tolerance of each robot's r*
        out["band_fraction"] = float(np.mean(np.abs(err[has_band]) <= tol))
    c = np.asarray(center, dtype=np.float64)[: p.shape[1]]
    out["centroid_offset_ft"] = float(np.linalg.norm(p.mean(axis=0) - c))
    out["center_distance_mean_ft"] = float(np.mean(np.linalg.norm(local, axis=1)))
    out["along_track_ft"] = float(local[:, 0].mean())
    out["cross_track_ft"] = float(local[:, 1].mean())
    if p.shape[1] == 3:
        out["vertical_offset_ft"] = float(local[:, 2].mean())
    out["across_width_ft"] = float(local[:, 1].max() - local[:, 1].min())
    out["along_depth_ft"] = float(local[:, 0].max() - local[:, 0].min())
    ring = ~geo.shell
    if ring.sum() >= 2:
        a, b, ang = principal_axes(geo.plane[ring])
        out["shape_major_ft"] = a
        out["shape_minor_ft"] = b
        out["shape_ratio"] = a / b if b > 0 else float("inf")
        elongated = b > 0 and a / b >= ELONGATED_RATIO
        out["shape_long_axis_deg"] = axis_to_track_deg(ang) if elongated else float("nan")
    # Bearings in each ring's scaled plane coordinates: even spacing on the band reads even.
    gaps = angular_gaps(geo.bearing[ring])
    if gaps.size:
        out["angular_gap_min_deg"] = float(np.degrees(gaps.min()))
        out["angular_gap_max_deg"] = float(np.degrees(gaps.max()))
        out["angular_gap_ratio"] = float(gaps.max() / max(gaps.min(), 1e-12))
        out["angular_gap_cv"] = gap_uniformity(gaps)
    banded_ring = ring & has_band
    if banded_ring.any():
        near = banded_ring & (np.abs(err) <= COVERAGE_TOL * tgt)
        cover = angular_gaps(geo.bearing[near])
        out["band_coverage_gap_max_deg"] = float(np.degrees(cover.max())) if cover.size else 360.0
        out["band_within_15pct_fraction"] = float(near.sum() / banded_ring.sum())
    if geo.ring3d.any():
        h = np.abs(geo.offset[geo.ring3d])
        out["plane_offset_max_ft"] = float(h.max())
        out["plane_offset_rms_ft"] = float(np.sqrt(np.mean(h**2)))
    if geo.shell.sum() >= 2:
        nn = nn_distances(p[geo.shell])
        out["nn_distance_min_ft"] = float(nn.min())
        out["nn_distance_max_ft"] = float(nn.max())
        out["nn_distance_mean_ft"] = float(nn.mean())
        out["nn_distance_cv"] = float(nn.std() / nn.mean()) if nn.mean() > 0 else float("inf")
    if nearest is not None and n > 1:
        v = _finite_min(nearest)
        if v is not None:
            out["min_separation_ft"] = v
            if avoid_distance is not None:
                dist = np.broadcast_to(np.asarray(avoid_distance, dtype=np.float64), (n,))
                with np.errstate(divide="ignore", invalid="ignore"):
                    ratio = np.asarray(nearest, dtype=np.float64) / dist
                r = _finite_min(ratio)
                if r is not None:
                    out["min_separation_avoid_ratio"] = r
    if clearance is not None:
        v = _finite_min(clearance)
        if v is not None:
            out["min_clearance_ft"] = v
    if speed is not None:
        out["speed_max_ft_s"] = float(np.max(speed))
        out["speed_mean_ft_s"] = float(np.mean(speed))
        if max_speed is not None:
            ms = np.broadcast_to(np.asarray(max_speed, dtype=np.float64), (n,))
            if np.isfinite(ms).any():
                with np.errstate(invalid="ignore"):
                    at = np.asarray(speed) >= (1.0 - SPEED_LIMIT_TOL) * ms
                out["speed_limit_fraction"] = float(np.mean(at))
    return out


def _finite_min(a: np.ndarray) -> float | None:
    """Least finite value of ``a`` (NaN and inf stand for "none"), None when there is none."""
    v = np.asarray(a, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.min()) if v.size else None
