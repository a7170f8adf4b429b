"""Metrics: pure functions over a recording (arrays or DataFrames in, numbers out).

:func:`frame_metrics` measures one recorded instant; :func:`time_series` applies it to every
frame of a trajectory (:func:`group_series`: to each group's robots alone); :func:`summarize`
reduces a series and a trajectory to the numbers of ``metrics.json``. Every key carries its
unit in its name (``_ft``, ``_deg``, ``_s``, ``_ft_s``); ratios and fractions have none. What
each metric means, and its tolerance, is listed in docs/reproduction.md ("Metrics").

Everything is computed from the trajectory and reference datasets (and the scenario's
parameters): positions in the formation frame are ``to_frame(p − centre, heading)`` with the
reference's centre and heading, so *along* is the path direction and *across* its left normal.
Each robot is measured against **its group's** formation in force at that instant (a
:class:`FormationSchedule` per group: the scenario's formation, then each ``set`` event's),
never the starting one: its radius ρ is the in-plane radius for a ring (2D, or a 3D ring in
the plane with normal ``plane_normal``) and the ellipsoidal radius for a shell, its bearing
is taken in its ring's plane, and a 3D ring adds its signed distance from that plane.
``nearest`` and ``clearance`` may be null (NaN in pandas): no neighbour within the avoidance
cut-off, no obstacle; the minima skip them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from swarmfield.fields.formation import (
    FormationParams,
    formation_radius,
    plane_basis,
    plane_offset,
    ring_radius,
    to_frame,
)

#: Speed within this fraction of ``max_speed`` counts as "at the speed limit".
SPEED_LIMIT_TOL = 0.05
#: A steering estimate within this angle (rad, 1°) of the limit counts as "at the limit".
STEER_LIMIT_TOL = float(np.deg2rad(1.0))
#: "Near the band" for the coverage metric: |ρ − r*| ≤ this fraction of r*.
COVERAGE_TOL = 0.15
#: The reference centre "moves" in a frame when it goes faster than this (ft/s).
MOVING_SPEED = 1e-6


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


def is_shell(params: FormationParams) -> bool:
    """True for a 3D shell (robots spread over the ellipsoid surface)."""
    return params.dim == 3 and params.shape == "shell"


def _band_widths(params: FormationParams) -> np.ndarray:
    """The widths the band radius is measured with: α, β (a ring's plane) or α, β, γ (shell)."""
    w = np.asarray(params.widths, dtype=np.float64)
    return w if is_shell(params) else w[:2]


def band_semi_axes(params: FormationParams, radius: float) -> tuple[float, ...]:
    """Semi-axes (ft) of the band where the formation radius equals ``radius``: along the
    ring's plane axes (the frame's x, y in 2D; e1, e2 of the plane in 3D), or along the
    frame's x, y, z for a shell. r·√(min w / w_k) ("elliptical"), r ("euclidean")."""
    w = _band_widths(params)
    if params.radius == "euclidean":
        return tuple(float(radius) for _ in w)
    return tuple(float(radius * np.sqrt(w.min() / wk)) for wk in w)


def band_axes(
    params: FormationParams, target: float | None = None
) -> tuple[float, float, float, float]:
    """(r*, d_c, band_x, band_y) ft of a formation: the band radius where S_in = S_out (0
    without a band, or ``target`` when given), d_c, and the band's first two semi-axes
    (:func:`band_semi_axes`): r*·√(min w / α) and r*·√(min w / β) ("elliptical" radius; r*
    for "euclidean"). In 2D the band is that ellipse turned by the reference heading about
    the centre; a 3D ring's lies along its plane's axes e1, e2
    (:func:`~swarmfield.fields.formation.plane_basis`)."""
    r = ring_radius(params) if target is None else float(target)
    a = band_semi_axes(params, r)
    return r, float(params.d_c), a[0], a[1]


def band_columns(params: FormationParams, target: float | None = None) -> dict[str, Any]:
    """The formation columns a run records for one group (``reference/``, ``groups/``):
    ``ring_radius``, ``d_c``, ``band_x``, ``band_y`` (ft, :func:`band_axes`) and in 3D
    ``band_z`` (ft: the shell's semi-axis along z; 0 for a ring), ``normal_x/y/z`` (the
    ring's unit plane normal in the formation frame; NaN for a shell) and ``shape``."""
    r, d_c, bx, by = band_axes(params, target)
    out: dict[str, Any] = {"ring_radius": r, "d_c": d_c, "band_x": bx, "band_y": by}
    if params.dim == 3:
        if is_shell(params):
            out["band_z"] = band_semi_axes(params, r)[2]
            n = (np.nan,) * 3
        else:
            out["band_z"] = 0.0
            n = tuple(float(v) for v in plane_basis(params.plane_normal)[2])
        out.update(normal_x=n[0], normal_y=n[1], normal_z=n[2], shape=params.shape)
    return out


def band_scale(params: FormationParams) -> np.ndarray:
    """Per-axis factors that turn band-local offsets (a ring's in-plane coordinates, a shell's
    frame coordinates) into coordinates where the band is a circle (sphere) of radius r*:
    √(w / min w) for the "elliptical" radius, 1 for "euclidean"."""
    w = _band_widths(params)
    if params.radius == "euclidean":
        return np.ones(w.size)
    return np.sqrt(w / w.min())


@dataclass(frozen=True)
class FormationSchedule:
    """The formation in force over a run: from ``starts[k]`` s on, ``params[k]`` with band
    radius ``targets[k]`` ft (r* where S_in = S_out unless given; 0 without a band).

    Build one with :meth:`constant` or :func:`swarmfield.recovery.formation_schedule` (the
    scenario's formation, then one segment per ``set`` event, from the step it applies at);
    :func:`swarmfield.recovery.formation_schedules` gives one per group.
    """

    starts: tuple[float, ...]
    params: tuple[FormationParams, ...]
    targets: tuple[float, ...] = field(default=())

    def __post_init__(self) -> None:
        if not self.params or len(self.starts) != len(self.params):
            raise ValueError("FormationSchedule: one start time per formation, at least one")
        if not self.targets:
            object.__setattr__(self, "targets", tuple(ring_radius(p) for p in self.params))

    @classmethod
    def constant(cls, params: FormationParams, target: float | None = None) -> FormationSchedule:
        """One formation for the whole run (r* from ``params`` unless ``target`` is given)."""
        r = ring_radius(params) if target is None else float(target)
        return cls((-np.inf,), (params,), (r,))

    def index(self, t: float) -> int:
        """Which segment is in force at ``t`` s (a ``set`` applied at t is in force at t)."""
        return max(0, int(np.searchsorted(self.starts, t + 1e-9, side="right")) - 1)

    def at(self, t: float) -> tuple[FormationParams, float]:
        """(params, r*) in force at ``t`` s."""
        k = self.index(t)
        return self.params[k], self.targets[k]

    @property
    def final(self) -> tuple[FormationParams, float]:
        """(params, r*) of the last segment."""
        return self.params[-1], self.targets[-1]


def as_schedule(params: FormationParams | FormationSchedule, target: float | None = None):
    """``params`` as a :class:`FormationSchedule` (a FormationParams is constant)."""
    if isinstance(params, FormationSchedule):
        return params
    return FormationSchedule.constant(params, target)


#: What the series functions accept as "the formation": one formation or schedule for every
#: robot, or one per group name (in the groups' order).
Formations = FormationParams | FormationSchedule | Mapping[str, FormationParams | FormationSchedule]


def as_schedules(params: Formations, target: float | None = None) -> dict[str, FormationSchedule]:
    """``params`` as {group name: schedule} (one formation for all: the key ``""``)."""
    if isinstance(params, Mapping):
        if not params:
            raise ValueError("formations: give at least one group's")
        return {str(k): as_schedule(v) for k, v in params.items()}
    return {"": as_schedule(params, target)}


def group_index(traj: pd.DataFrame, names: Sequence[str]) -> np.ndarray:
    """Each trajectory row's index into ``names`` from its ``group`` column (all 0 without
    the column, or with a single name ``""`` standing for every robot)."""
    n = len(traj)
    if "group" not in traj or list(names) == [""] or len(names) == 1:
        return np.zeros(n, dtype=np.int64)
    values = traj["group"].astype(str)
    codes = values.map({str(name): k for k, name in enumerate(names)})
    if codes.isna().any():
        bad = values.to_numpy()[np.flatnonzero(codes.isna().to_numpy())[0]]
        raise ValueError(f"group {bad!r} in the trajectory; groups: {', '.join(names)}")
    return codes.to_numpy(dtype=np.int64)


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


def band_tolerance(target_radius: float) -> float:
    """Half-width (ft) of "inside the band": max(0.5 ft, 5 % of the band radius)."""
    return max(0.5, 0.05 * float(target_radius))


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


# -- each robot against its group's formation ------------------------------------------------


@dataclass(frozen=True)
class BandGeometry:
    """Each of n robots measured against its group's formation in force.

    Attributes
    ----------
    local : (n, d) offsets from the centre in the formation frame (ft).
    rho : (n,) formation radius (ft): in-plane for a ring, ellipsoidal for a shell.
    target : (n,) r* (ft) of the robot's formation (0: no band).
    plane : (n, 2) coordinates in the ring's plane (ft; along e1, e2; NaN for a shell).
    bearing : (n,) bearing (rad) in the plane's scaled coordinates, where the band is a
        circle (NaN for a shell).
    offset : (n,) signed distance (ft) from a 3D ring's plane (0 in 2D, NaN for a shell).
    shell, ring3d : (n,) which robots belong to a shell / a 3D ring.
    """

    local: np.ndarray
    rho: np.ndarray
    target: np.ndarray
    plane: np.ndarray
    bearing: np.ndarray
    offset: np.ndarray
    shell: np.ndarray
    ring3d: np.ndarray


def _per_group(params: Any, targets: Any) -> tuple[list[FormationParams], np.ndarray]:
    forms = [params] if isinstance(params, FormationParams) else list(params)
    t = np.asarray(targets, dtype=np.float64).reshape(-1)
    if t.size == 1 and len(forms) > 1:
        t = np.full(len(forms), float(t[0]))
    if t.size != len(forms):
        raise ValueError(f"{t.size} band radii for {len(forms)} formations")
    return forms, t


def band_geometry(
    positions: np.ndarray,
    center: np.ndarray,
    heading: float,
    params: FormationParams | Sequence[FormationParams],
    targets: float | Sequence[float],
    group: np.ndarray | None = None,
) -> BandGeometry:
    """:class:`BandGeometry` of robots at ``positions`` (n, d) ft about ``center`` (d,) with
    the formation frame turned by ``heading`` rad; robot i against ``params[group[i]]`` with
    band radius ``targets[group[i]]`` ft (one formation and radius: every robot's)."""
    forms, tg = _per_group(params, targets)
    p = np.asarray(positions, dtype=np.float64)
    n, d = p.shape
    g = np.zeros(n, np.int64) if group is None else np.asarray(group, dtype=np.int64)
    c = np.asarray(center, dtype=np.float64)[:d]
    local = to_frame(p - c, heading) if n else np.zeros((0, d))
    rho = np.zeros(n)
    plane = np.full((n, 2), np.nan)
    bearing = np.full(n, np.nan)
    offset = np.zeros(n)
    shell = np.zeros(n, dtype=bool)
    ring3d = np.zeros(n, dtype=bool)
    for k, f in enumerate(forms):
        rows = np.flatnonzero(g == k)
        if rows.size == 0:
            continue
        q = local[rows]
        rho[rows] = formation_radius(q, f)
        if is_shell(f):
            shell[rows] = True
            offset[rows] = np.nan
            continue
        if f.dim == 3:
            e1, e2, _ = plane_basis(f.plane_normal)
            ab = np.stack([q @ e1, q @ e2], axis=1)
            offset[rows] = plane_offset(q, f)
            ring3d[rows] = True
        else:
            ab = q[:, :2]
        plane[rows] = ab
        scaled = ab * band_scale(f)
        bearing[rows] = np.arctan2(scaled[:, 1], scaled[:, 0])
    return BandGeometry(local, rho, tg[g], plane, bearing, offset, shell, ring3d)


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
        out["shape_long_axis_deg"] = axis_to_track_deg(ang)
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


# -- a whole recording ---------------------------------------------------------------------------


def _frames(traj: pd.DataFrame):
    """(t, rows) for each recorded instant, in time order (rows grouped by t as recorded)."""
    t = traj["t"].to_numpy()
    if t.size == 0:
        return
    cuts = np.flatnonzero(np.diff(t)) + 1
    starts = np.concatenate([[0], cuts])
    ends = np.concatenate([cuts, [t.size]])
    for a, b in zip(starts, ends, strict=True):
        yield float(t[a]), slice(int(a), int(b))


def _turn_counts(traj: pd.DataFrame, limits: VehicleLimits | None) -> pd.DataFrame:
    """Per frame (index t): ``at``, the live robots at the steering (or turn-rate) limit over
    the interval that ends at that frame, and ``n``, the live robots measured (see
    :func:`turn_saturation`); ``at`` is 0 for a vehicle without such a limit."""
    d = traj[["t", "robot", "x", "y", "heading", "alive"]].sort_values(
        ["robot", "t"], kind="stable"
    )
    same = d["robot"].to_numpy()[1:] == d["robot"].to_numpy()[:-1]
    alive = d["alive"].to_numpy().astype(bool)
    ok = same & alive[1:] & alive[:-1]
    x, y, h, t = (d[c].to_numpy(dtype=np.float64) for c in ("x", "y", "heading", "t"))
    truck = limits is not None and limits.wheelbase is not None and limits.steer_limit is not None
    if truck:
        est = steer_estimate(x[:-1], y[:-1], h[:-1], x[1:], y[1:], h[1:], limits.wheelbase)
        with np.errstate(invalid="ignore"):
            at = np.abs(est) >= limits.steer_limit - STEER_LIMIT_TOL
    elif limits is not None and limits.max_turn_rate is not None:
        dpsi = np.mod(h[1:] - h[:-1] + np.pi, 2.0 * np.pi) - np.pi
        with np.errstate(divide="ignore", invalid="ignore"):
            rate = np.abs(dpsi) / (t[1:] - t[:-1])
        at = rate >= 0.99 * limits.max_turn_rate
    else:
        at = np.zeros(max(t.size - 1, 0), dtype=bool)
    frame = pd.DataFrame({"t": t[1:][ok], "at": at[ok].astype(float)})
    counts = frame.groupby("t")["at"].agg(["sum", "count"])
    return counts.rename(columns={"sum": "at", "count": "n"})


def _has_turn_limit(limits: VehicleLimits | None) -> bool:
    if limits is None:
        return False
    truck = limits.wheelbase is not None and limits.steer_limit is not None
    return truck or limits.max_turn_rate is not None


def turn_saturation(traj: pd.DataFrame, limits: VehicleLimits) -> pd.Series | None:
    """Per frame (indexed by t), the fraction of live robots at the steering (or turn-rate)
    limit over the interval that ends at that frame; None when the vehicle has no such limit.

    RC truck: |:func:`steer_estimate`| ≥ steer_limit − 1°. Unicycle: |Δψ/Δt| ≥ 99 % of the
    turn-rate limit. Both are means over the recording interval, so they count only intervals
    saturated throughout: a lower bound on the time at the limit.
    """
    if not _has_turn_limit(limits):
        return None
    c = _turn_counts(traj, limits)
    return c["at"] / c["n"]


def _limits_list(
    limits: VehicleLimits | Mapping[str, VehicleLimits] | None, names: Sequence[str]
) -> list[VehicleLimits | None]:
    if limits is None or isinstance(limits, VehicleLimits):
        return [limits] * len(names)
    return [limits.get(name) for name in names]


def _avoid_lookup(
    groups: pd.DataFrame | None, ref_by_t: pd.DataFrame, names: Sequence[str]
) -> pd.DataFrame | None:
    """Per frame (index t), each group's avoidance distance D (ft), one column per name:
    from the ``groups/`` table when given, else the reference's (one D for all)."""
    if groups is not None and not groups.empty and "avoid_distance" in groups:
        piv = groups.drop_duplicates(["t", "group"]).pivot(
            index="t", columns="group", values="avoid_distance"
        )
        if list(names) == [""] or len(names) == 1:
            if piv.shape[1] == 1:
                return pd.DataFrame({names[0]: piv.iloc[:, 0]})
        elif set(names) <= set(piv.columns):
            return piv[list(names)]
    if "avoid_distance" in ref_by_t:
        return pd.DataFrame({name: ref_by_t["avoid_distance"] for name in names})
    return None


def time_series(
    traj: pd.DataFrame,
    ref: pd.DataFrame,
    params: Formations,
    target_radius: float | None = None,
    *,
    limits: VehicleLimits | Mapping[str, VehicleLimits] | None = None,
    groups: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """:func:`frame_metrics` for every recorded instant; one row per t.

    ``params`` is the formation, a :class:`FormationSchedule` of the formations in force over
    the run, or one of them per group name (``{name: schedule}``, in the groups' order; each
    robot is then measured against its ``group``'s); each frame is measured against the one
    in force at its time (its band radius is the column ``ring_radius_target_ft``, its
    tolerance ``band_tol_ft``). ``target_radius`` (ft) overrides r* of a single formation.
    The trajectory may hold ``z`` (3D) and ``group``; the reference ``center_z``.

    With ``limits`` (one, or one per group name), adds ``speed_limit_fraction`` and
    ``turn_limit_fraction`` (the fraction of live robots at their vehicle's speed / steering
    limit in each frame; see :func:`turn_saturation`). ``groups`` (the ``groups/`` table:
    t, group, avoid_distance) gives each group's avoidance distance for
    ``min_separation_avoid_ratio``; without it the reference's ``avoid_distance`` is used.
    """
    schedules = as_schedules(params, target_radius)
    names = list(schedules)
    sched = list(schedules.values())
    g_all = group_index(traj, names)
    dim = 3 if "z" in traj else 2
    ref_by_t = ref.drop_duplicates("t").set_index("t")
    centre_cols = ["center_x", "center_y", "center_z"][:dim]
    if dim == 3 and "center_z" not in ref_by_t:
        ref_by_t = ref_by_t.assign(center_z=0.0)
    pos = traj[["x", "y", "z"][:dim]].to_numpy(dtype=np.float64)
    cols = {c: traj[c].to_numpy() for c in ("speed", "alive")}
    for c in ("nearest", "clearance"):  # nullable: NaN where there is none
        cols[c] = traj[c].to_numpy(dtype=np.float64, na_value=np.nan)
    lims = _limits_list(limits, names)
    max_speed = np.array(
        [np.nan if v is None or v.max_speed is None else v.max_speed for v in lims]
    )
    with_speed_limit = limits is not None and np.isfinite(max_speed).any()
    avoid = _avoid_lookup(groups, ref_by_t, names)
    row_of = {t: k for k, t in enumerate(ref_by_t.index.to_numpy(dtype=np.float64))}
    centres = ref_by_t[centre_cols].to_numpy(dtype=np.float64)
    headings = ref_by_t["heading"].to_numpy(dtype=np.float64)
    avoid_of: dict[float, np.ndarray] = {}
    if avoid is not None:
        values = avoid.to_numpy(dtype=np.float64)
        avoid_of = {t: values[k] for k, t in enumerate(avoid.index.to_numpy(dtype=np.float64))}
    rows = []
    for t, sl in _frames(traj):
        alive = cols["alive"][sl].astype(bool)
        g = g_all[sl][alive]
        j = row_of[t]
        now = [s.at(t) for s in sched]
        dist = avoid_of[t][g] if t in avoid_of else None
        m = frame_metrics(
            pos[sl][alive],
            centres[j],
            float(headings[j]),
            [f for f, _ in now],
            [x for _, x in now],
            nearest=cols["nearest"][sl][alive],
            clearance=cols["clearance"][sl][alive],
            speed=cols["speed"][sl][alive],
            max_speed=max_speed[g] if with_speed_limit else None,
            group=g,
            avoid_distance=dist,
        )
        m["t"] = t
        rows.append(m)
    if not rows:
        return pd.DataFrame()
    series = pd.DataFrame(rows).set_index("t")
    if any(_has_turn_limit(v) for v in lims):
        counts = [_turn_counts(traj[g_all == k], lims[k]) for k in range(len(names))]
        total = pd.concat(counts).groupby(level=0).sum()
        frac = total["at"] / total["n"]
        series["turn_limit_fraction"] = frac.reindex(series.index).fillna(0.0)
    return series


def group_series(
    traj: pd.DataFrame,
    ref: pd.DataFrame,
    params: Mapping[str, FormationParams | FormationSchedule],
    *,
    limits: VehicleLimits | Mapping[str, VehicleLimits] | None = None,
    groups: pd.DataFrame | None = None,
) -> dict[str, pd.DataFrame]:
    """:func:`time_series` of each group's robots alone against its own formation, keyed by
    group name (``params``: {name: formation or schedule}, in the groups' order). A group's
    ``min_separation_ft`` is its robots' distance to their nearest neighbour of any group."""
    schedules = as_schedules(params)
    names = list(schedules)
    g_all = group_index(traj, names)
    lims = _limits_list(limits, names)
    out = {}
    for k, name in enumerate(names):
        own = None if groups is None or "group" not in groups else groups[groups["group"] == name]
        out[name] = time_series(traj[g_all == k], ref, schedules[name], limits=lims[k], groups=own)
    return out


def per_robot_window(traj: pd.DataFrame, ref: pd.DataFrame, t0: float) -> pd.DataFrame:
    """Per live robot over t ≥ t0: range (ft) of its distance to the centre (3D in a 3D run)
    and mean angular rate (rad/s) of its bearing about the centre in the x–y plane."""
    w = traj[(traj["t"] >= t0 - 1e-9) & traj["alive"].astype(bool)]
    if w.empty:
        return pd.DataFrame(columns=["radius_range_ft", "angular_rate_rad_s"])
    r = ref.drop_duplicates("t").set_index("t")
    dx = w["x"].to_numpy() - r.loc[w["t"], "center_x"].to_numpy()
    dy = w["y"].to_numpy() - r.loc[w["t"], "center_y"].to_numpy()
    dz = np.zeros_like(dx)
    if "z" in w:
        cz = r.loc[w["t"], "center_z"].to_numpy() if "center_z" in r else 0.0
        dz = w["z"].to_numpy() - cz
    robot = w["robot"].to_numpy()
    t = w["t"].to_numpy()
    rad = np.sqrt(dx * dx + dy * dy + dz * dz)
    th = np.arctan2(dy, dx)
    # Vectorised over robots (no per-robot Python): sort by (robot, t), then reduce segments.
    order = np.lexsort((t, robot))
    robot, t, rad, th = robot[order], t[order], rad[order], th[order]
    starts = np.flatnonzero(np.concatenate(([True], robot[1:] != robot[:-1])))
    ends = np.concatenate((starts[1:], [robot.size])) - 1
    step = np.diff(th, prepend=th[:1])
    step = np.mod(step + np.pi, 2.0 * np.pi) - np.pi  # what np.unwrap adds, per sample
    step[starts] = 0.0
    turned = np.add.reduceat(step, starts)
    span = t[ends] - t[starts]
    rate = np.divide(turned, span, out=np.zeros_like(turned), where=span > 0)
    out = pd.DataFrame(
        {
            "radius_range_ft": np.maximum.reduceat(rad, starts) - np.minimum.reduceat(rad, starts),
            "angular_rate_rad_s": rate,
        },
        index=pd.Index(robot[starts], name="robot"),
    )
    return out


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


def reference_phases(ref: pd.DataFrame) -> list[tuple[str, float, float]]:
    """(kind, first t, last t) of each run of frames where the reference centre is
    ``"still"`` or ``"moving"`` (faster than :data:`MOVING_SPEED`, from each frame to the
    next; the last frame as the one before), in time order."""
    r = ref.drop_duplicates("t").sort_values("t")
    t = r["t"].to_numpy(dtype=np.float64)
    if t.size == 0:
        return []
    if t.size == 1:
        return [("still", float(t[0]), float(t[0]))]
    cols = [c for c in ("center_x", "center_y", "center_z") if c in r]
    c = r[cols].to_numpy(dtype=np.float64)
    v = np.linalg.norm(np.diff(c, axis=0), axis=1) / np.diff(t)
    moving = np.append(v, v[-1]) > MOVING_SPEED
    cuts = np.flatnonzero(moving[1:] != moving[:-1]) + 1
    starts = np.concatenate([[0], cuts])
    ends = np.concatenate([cuts, [t.size]]) - 1
    return [
        ("moving" if moving[a] else "still", float(t[a]), float(t[b]))
        for a, b in zip(starts, ends, strict=True)
    ]


def _opt(x: Any) -> float | None:
    v = float(x)
    return v if np.isfinite(v) else None


#: Reductions over a window: (series column, how, metrics.json name after ``final_``).
_WINDOW_KEYS = (
    ("radius_mean_ft", "mean", "ring_radius_mean_ft"),
    ("radius_std_ft", "mean", "ring_radius_std_ft"),
    ("band_error_rms_ft", "mean", "band_error_rms_ft"),
    ("band_error_max_ft", "max", "band_error_max_ft"),
    ("radius_error_mean_ft", "mean", "radius_error_mean_ft"),
    ("angular_gap_min_deg", "min", "angular_gap_min_deg"),
    ("angular_gap_max_deg", "max", "angular_gap_max_deg"),
    ("angular_gap_ratio", "max", "angular_gap_ratio_max"),
    ("min_separation_ft", "min", "min_separation_ft"),
    ("min_separation_avoid_ratio", "min", "min_separation_avoid_ratio"),
    ("plane_offset_max_ft", "max", "plane_offset_max_ft"),
    ("plane_offset_rms_ft", "mean", "plane_offset_rms_ft"),
    ("nn_distance_min_ft", "min", "nn_distance_min_ft"),
    ("nn_distance_max_ft", "max", "nn_distance_max_ft"),
    ("nn_distance_mean_ft", "mean", "nn_distance_mean_ft"),
    ("nn_distance_cv", "mean", "nn_distance_cv"),
    ("nn_distance_cv", "max", "nn_distance_cv_max"),
)


def _reduce(rows: pd.DataFrame, keys=_WINDOW_KEYS, prefix: str = "final_") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for col, how, name in keys:
        if col in rows:
            out[f"{prefix}{name}"] = _opt(getattr(rows[col], how)())
    return out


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
    ``still_*`` / ``moving_*`` keys (:func:`phase_summary`).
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
    return out


#: What :func:`phase_summary` reports per phase: (series column, how, name).
_PHASE_KEYS = (
    ("radius_mean_ft", "mean", "ring_radius_mean_ft"),
    ("radius_error_mean_ft", "mean", "radius_error_mean_ft"),
    ("band_error_rms_ft", "mean", "band_error_rms_ft"),
    ("band_error_max_ft", "max", "band_error_max_ft"),
    ("angular_gap_ratio", "max", "angular_gap_ratio_max"),
    ("plane_offset_max_ft", "max", "plane_offset_max_ft"),
    ("nn_distance_cv", "mean", "nn_distance_cv"),
    ("min_separation_ft", "min", "min_separation_ft"),
    ("min_separation_avoid_ratio", "min", "min_separation_avoid_ratio"),
)
#: The worst over the phases of one kind: max for errors and ratios, min for separations.
_WORST = {"min_separation_ft": min, "min_separation_avoid_ratio": min}


def phase_summary(series: pd.DataFrame, ref: pd.DataFrame, window: float = 10.0) -> dict:
    """Band numbers while the reference centre holds still and while it moves.

    Only for a reference that moves part of the time (a path): ``phases`` lists each run of
    still or moving frames (:func:`reference_phases`: ``kind``, ``start_s``, ``end_s``,
    ``duration_s``) with ``settled_s``, the time from which every robot stays within the band
    tolerance to the phase's end (:func:`_settled`; None when that never happens), and its
    numbers from then on (``window_start_s``; a phase that never settles: over its last
    ``window`` s). ``still_<key>`` / ``moving_<key>`` give the worst over the phases
    of that kind (the largest error, gap ratio or spread; the smallest separation) and
    ``still_all_settled`` / ``moving_all_settled`` whether every one of them settled. Keys:
    ring_radius_mean_ft, radius_error_mean_ft, band_error_rms_ft, band_error_max_ft,
    angular_gap_ratio_max, plane_offset_max_ft, nn_distance_cv, min_separation_ft,
    min_separation_avoid_ratio (those the series has).
    """
    if series.empty:
        return {}
    t = series.index.to_numpy(dtype=np.float64)
    ref = ref[(ref["t"] >= t.min() - 1e-9) & (ref["t"] <= t.max() + 1e-9)]
    phases = reference_phases(ref)
    if {k for k, _, _ in phases} != {"still", "moving"}:
        return {}
    names = [name for col, _, name in _PHASE_KEYS if col in series]
    worst: dict[str, dict[str, Any]] = {
        kind: {**dict.fromkeys(names), "all_settled": True} for kind in ("still", "moving")
    }
    listed = []
    for kind, a, b in phases:
        rows = series[(t >= a - 1e-9) & (t <= b + 1e-9)]
        settled = _settled(rows)
        w0 = settled if settled is not None else max(a, b - window)
        rows = rows[rows.index.to_numpy(dtype=np.float64) >= w0 - 1e-9]
        entry: dict[str, Any] = {
            "kind": kind,
            "start_s": a,
            "end_s": b,
            "duration_s": b - a,
            "settled_s": settled,
            "window_start_s": w0,
        }
        entry.update(_reduce(rows, _PHASE_KEYS, prefix=""))
        listed.append(entry)
        w = worst[kind]
        w["all_settled"] = bool(w["all_settled"] and settled is not None)
        for name in names:
            v = entry.get(name)
            if v is not None:
                w[name] = v if w[name] is None else _WORST.get(name, max)(w[name], v)
    out: dict[str, Any] = {"phases": listed}
    for kind in ("still", "moving"):
        for name, v in worst[kind].items():
            out[f"{kind}_{name}"] = v
    return out


def _settled(rows: pd.DataFrame) -> float | None:
    """First time (s) from which every robot stays within the band tolerance to the end of
    ``rows`` (a span of a series): band_error_max_ft ≤ band_tol_ft and, for a 3D ring,
    plane_offset_max_ft ≤ band_tol_ft. None when it never does (or there is no band)."""
    if rows.empty or "band_error_max_ft" not in rows or "band_tol_ft" not in rows:
        return None
    tol = rows["band_tol_ft"].to_numpy(dtype=np.float64)
    err = rows["band_error_max_ft"].to_numpy(dtype=np.float64)
    if "plane_offset_max_ft" in rows:
        err = np.fmax(err, rows["plane_offset_max_ft"].to_numpy(dtype=np.float64))
    with np.errstate(invalid="ignore"):
        return converge_time(rows.index.to_numpy(dtype=np.float64), err - tol, 0.0)


def _shape_summary(
    series: pd.DataFrame, fin: pd.DataFrame, target_radius: float, window: float
) -> dict[str, Any]:
    """Band, gap, path-tracking and shape numbers: final window and after convergence."""
    out: dict[str, Any] = {}
    if target_radius > 0:
        out["band_tol_ft"] = band_tolerance(target_radius)
        if "band_tol_ft" in fin and np.isfinite(fin["band_tol_ft"].iloc[-1]):
            out["band_tol_ft"] = float(fin["band_tol_ft"].iloc[-1])
    for key, how in (
        ("band_fraction", "mean"),
        ("angular_gap_cv", "mean"),
        ("center_distance_mean_ft", "mean"),
        ("shape_ratio", "mean"),
        ("shape_long_axis_deg", "mean"),
        ("shape_major_ft", "mean"),
        ("shape_minor_ft", "mean"),
        ("along_track_ft", "mean"),
        ("across_width_ft", "mean"),
        ("vertical_offset_ft", "mean"),
    ):
        if key in fin:
            out[f"final_{key}"] = _opt(getattr(fin[key], how)())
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
        for col, how in (
            ("band_error_max_ft", "max"),
            ("plane_offset_max_ft", "max"),
            ("min_separation_ft", "min"),
            ("min_separation_avoid_ratio", "min"),
        ):
            if col in after:
                out[f"converged_{col}"] = _opt(getattr(after[col], how)())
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
