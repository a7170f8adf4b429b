"""Metrics: pure functions over a recording (arrays or DataFrames in, numbers out).

:func:`frame_metrics` measures one recorded instant; :func:`time_series` applies it to every
frame of a trajectory; :func:`summarize` reduces a series and a trajectory to the numbers of
``metrics.json``. Every key carries its unit in its name (``_ft``, ``_deg``, ``_s``, ``_ft_s``);
ratios and fractions have none. What each metric means, and its tolerance, is listed in
docs/reproduction.md ("Metrics").

Everything is computed from the trajectory and reference datasets (and the scenario's
parameters): positions in the formation frame are ``to_frame(p − centre, heading)`` with the
reference's centre and heading, so *along* is the path direction and *across* its left normal.
Each frame is measured against the formation in force at that instant (a
:class:`FormationSchedule`: the scenario's formation, then each ``set`` event's), never the
starting one. ``nearest`` and ``clearance`` may be null (NaN in pandas): no neighbour within
the avoidance cut-off, no obstacle; the minima skip them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from swarmfield.fields.formation import FormationParams, formation_radius, ring_radius, to_frame

#: Speed within this fraction of ``max_speed`` counts as "at the speed limit".
SPEED_LIMIT_TOL = 0.05
#: A steering estimate within this angle (rad, 1°) of the limit counts as "at the limit".
STEER_LIMIT_TOL = float(np.deg2rad(1.0))
#: "Near the band" for the coverage metric: |ρ − r*| ≤ this fraction of r*.
COVERAGE_TOL = 0.15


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


def band_axes(
    params: FormationParams, target: float | None = None
) -> tuple[float, float, float, float]:
    """(r*, d_c, band_x, band_y) ft of a formation: the band radius where S_in = S_out (0
    without a band, or ``target`` when given), d_c, and the band's semi-axes in the formation
    frame, r*·√(min w / α) along x and r*·√(min w / β) along y ("elliptical" radius; r* for
    "euclidean"). The band is that ellipse turned by the reference heading about the centre.
    """
    r = ring_radius(params) if target is None else float(target)
    if params.radius == "euclidean":
        return r, float(params.d_c), r, r
    w = np.asarray(params.widths[:2], dtype=np.float64)
    bx, by = r * np.sqrt(w.min() / w[0]), r * np.sqrt(w.min() / w[1])
    return r, float(params.d_c), float(bx), float(by)


def band_scale(params: FormationParams) -> np.ndarray:
    """Per-axis factors (x, y) that turn frame-local offsets into coordinates where the band is
    a circle of radius r* (√(w / min w) for the "elliptical" radius, 1 for "euclidean")."""
    if params.radius == "euclidean":
        return np.ones(2)
    w = np.asarray(params.widths[:2], dtype=np.float64)
    return np.sqrt(w / w.min())


@dataclass(frozen=True)
class FormationSchedule:
    """The formation in force over a run: from ``starts[k]`` s on, ``params[k]`` with band
    radius ``targets[k]`` ft (r* where S_in = S_out unless given; 0 without a band).

    Build one with :meth:`constant` or :func:`swarmfield.recovery.formation_schedule` (the
    scenario's formation, then one segment per ``set`` event, from the step it applies at).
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
    the recorded ``clearance`` column stores that as null)."""
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    c = np.asarray(centers, dtype=np.float64).reshape(-1, 2)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if c.shape[0] == 0:
        return np.full(p.shape[0], np.inf)
    d = np.hypot(p[:, None, 0] - c[None, :, 0], p[:, None, 1] - c[None, :, 1]) - r[None, :]
    return d.min(axis=1)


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


# -- one frame ---------------------------------------------------------------------------------


def frame_metrics(
    xy: np.ndarray,
    center: np.ndarray,
    heading: float,
    params: FormationParams,
    target_radius: float,
    *,
    nearest: np.ndarray | None = None,
    clearance: np.ndarray | None = None,
    speed: np.ndarray | None = None,
    max_speed: float | None = None,
) -> dict[str, float]:
    """Metrics of one instant for the live robots at ``xy`` (n, 2) ft, against the formation
    ``params`` with band radius ``target_radius`` ft (0: no band).

    ``nearest`` and ``clearance`` may hold NaN (null: no neighbour within the cut-off, no
    obstacle); their minima skip it and are left out when nothing is finite.
    """
    n = xy.shape[0]
    out: dict[str, float] = {"alive_count": float(n), "ring_radius_target_ft": float(target_radius)}
    if target_radius > 0:
        out["band_tol_ft"] = band_tolerance(target_radius)
    if n == 0:
        return out
    local = to_frame(xy - center, heading)
    rho = formation_radius(local, params)
    out["radius_mean_ft"] = float(rho.mean())
    out["radius_std_ft"] = float(rho.std())
    out["band_error_rms_ft"] = float(np.sqrt(np.mean((rho - target_radius) ** 2)))
    if target_radius > 0:
        out["band_fraction"] = band_fraction(rho, target_radius, band_tolerance(target_radius))
    out["centroid_offset_ft"] = float(np.hypot(*(xy.mean(axis=0) - center)))
    out["center_distance_mean_ft"] = float(np.mean(np.hypot(local[:, 0], local[:, 1])))
    along, cross = local[:, 0].mean(), local[:, 1].mean()
    out["along_track_ft"] = float(along)
    out["cross_track_ft"] = float(cross)
    out["across_width_ft"] = float(local[:, 1].max() - local[:, 1].min())
    out["along_depth_ft"] = float(local[:, 0].max() - local[:, 0].min())
    if n >= 2:
        a, b, ang = principal_axes(local)
        out["shape_major_ft"] = a
        out["shape_minor_ft"] = b
        out["shape_ratio"] = a / b if b > 0 else float("inf")
        out["shape_long_axis_deg"] = axis_to_track_deg(ang)
    # Bearings in the formation's scaled coordinates: even spacing on the band, ellipse or not.
    scaled = local[:, :2] * band_scale(params)
    gaps = angular_gaps(np.arctan2(scaled[:, 1], scaled[:, 0]))
    if gaps.size:
        out["angular_gap_min_deg"] = float(np.degrees(gaps.min()))
        out["angular_gap_max_deg"] = float(np.degrees(gaps.max()))
        out["angular_gap_ratio"] = float(gaps.max() / max(gaps.min(), 1e-12))
        out["angular_gap_cv"] = gap_uniformity(gaps)
    if target_radius > 0:
        gap, near = band_coverage_gap(scaled, rho, target_radius)
        out["band_coverage_gap_max_deg"] = gap
        out["band_within_15pct_fraction"] = near
    if nearest is not None and n > 1:
        v = _finite_min(nearest)
        if v is not None:
            out["min_separation_ft"] = v
    if clearance is not None:
        v = _finite_min(clearance)
        if v is not None:
            out["min_clearance_ft"] = v
    if speed is not None:
        out["speed_max_ft_s"] = float(np.max(speed))
        out["speed_mean_ft_s"] = float(np.mean(speed))
        if max_speed is not None:
            at = speed >= (1.0 - SPEED_LIMIT_TOL) * max_speed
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


def turn_saturation(traj: pd.DataFrame, limits: VehicleLimits) -> pd.Series | None:
    """Per frame (indexed by t), the fraction of live robots at the steering (or turn-rate)
    limit over the interval that ends at that frame; None when the vehicle has no such limit.

    RC truck: |:func:`steer_estimate`| ≥ steer_limit − 1°. Unicycle: |Δψ/Δt| ≥ 99 % of the
    turn-rate limit. Both are means over the recording interval, so they count only intervals
    saturated throughout: a lower bound on the time at the limit.
    """
    truck = limits.wheelbase is not None and limits.steer_limit is not None
    if not truck and limits.max_turn_rate is None:
        return None
    d = traj[["t", "robot", "x", "y", "heading", "alive"]].sort_values(
        ["robot", "t"], kind="stable"
    )
    same = d["robot"].to_numpy()[1:] == d["robot"].to_numpy()[:-1]
    alive = d["alive"].to_numpy()
    ok = same & alive[1:] & alive[:-1]
    x, y, h, t = (d[c].to_numpy() for c in ("x", "y", "heading", "t"))
    if truck:
        est = steer_estimate(x[:-1], y[:-1], h[:-1], x[1:], y[1:], h[1:], limits.wheelbase)
        with np.errstate(invalid="ignore"):
            at = np.abs(est) >= limits.steer_limit - STEER_LIMIT_TOL
    else:
        dpsi = np.mod(h[1:] - h[:-1] + np.pi, 2.0 * np.pi) - np.pi
        with np.errstate(divide="ignore", invalid="ignore"):
            rate = np.abs(dpsi) / (t[1:] - t[:-1])
        at = rate >= 0.99 * limits.max_turn_rate
    frame = pd.DataFrame({"t": t[1:][ok], "at": at[ok].astype(float)})
    return frame.groupby("t")["at"].mean()


def time_series(
    traj: pd.DataFrame,
    ref: pd.DataFrame,
    params: FormationParams | FormationSchedule,
    target_radius: float | None = None,
    *,
    limits: VehicleLimits | None = None,
) -> pd.DataFrame:
    """:func:`frame_metrics` for every recorded instant; one row per t.

    ``params`` is the formation, or a :class:`FormationSchedule` of the formations in force
    over the run; each frame is measured against the one in force at its time (its band
    radius is the column ``ring_radius_target_ft``, its tolerance ``band_tol_ft``).
    ``target_radius`` (ft) overrides r* of a single formation.

    With ``limits``, adds ``speed_limit_fraction`` and ``turn_limit_fraction`` (the fraction
    of live robots at the speed / steering limit in each frame; see :func:`turn_saturation`).
    """
    schedule = as_schedule(params, target_radius)
    ref_by_t = ref.drop_duplicates("t").set_index("t")
    cols = {c: traj[c].to_numpy() for c in ("x", "y", "speed", "alive")}
    for c in ("nearest", "clearance"):  # nullable: NaN where there is none
        cols[c] = traj[c].to_numpy(dtype=np.float64, na_value=np.nan)
    max_speed = limits.max_speed if limits is not None else None
    rows = []
    for t, sl in _frames(traj):
        alive = cols["alive"][sl].astype(bool)
        xy = np.stack([cols["x"][sl][alive], cols["y"][sl][alive]], axis=1)
        r = ref_by_t.loc[t]
        form, target = schedule.at(t)
        m = frame_metrics(
            xy,
            np.array([r["center_x"], r["center_y"]]),
            float(r["heading"]),
            form,
            target,
            nearest=cols["nearest"][sl][alive],
            clearance=cols["clearance"][sl][alive],
            speed=cols["speed"][sl][alive],
            max_speed=max_speed,
        )
        m["t"] = t
        rows.append(m)
    if not rows:
        return pd.DataFrame()
    series = pd.DataFrame(rows).set_index("t")
    if limits is not None:
        sat = turn_saturation(traj, limits)
        if sat is not None:
            series["turn_limit_fraction"] = sat.reindex(series.index).fillna(0.0)
    return series


def per_robot_window(traj: pd.DataFrame, ref: pd.DataFrame, t0: float) -> pd.DataFrame:
    """Per live robot over t ≥ t0: radius range (ft) and mean angular rate (rad/s)."""
    w = traj[(traj["t"] >= t0 - 1e-9) & traj["alive"]]
    if w.empty:
        return pd.DataFrame(columns=["radius_range_ft", "angular_rate_rad_s"])
    r = ref.set_index("t").loc[w["t"], ["center_x", "center_y"]].to_numpy()
    dx = w["x"].to_numpy() - r[:, 0]
    dy = w["y"].to_numpy() - r[:, 1]
    robot = w["robot"].to_numpy()
    t = w["t"].to_numpy()
    rad = np.hypot(dx, dy)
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
        tol = np.array([band_tolerance(r) if r > 0 else np.nan for r in target])
        with np.errstate(invalid="ignore"):
            return converge_time(t, err - tol, 0.0)
    r = series["radius_mean_ft"].to_numpy()
    final = float(np.mean(r[t >= t[-1] - window - 1e-9]))
    return converge_time(t, np.abs(r - final), max(0.5, 0.1 * final))


def _opt(x: Any) -> float | None:
    v = float(x)
    return v if np.isfinite(v) else None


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
    such limit).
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
    for key, how in (
        ("radius_mean_ft", "mean"),
        ("radius_std_ft", "mean"),
        ("band_error_rms_ft", "mean"),
        ("angular_gap_min_deg", "min"),
        ("angular_gap_max_deg", "max"),
        ("min_separation_ft", "min"),
    ):
        if key in fin:
            name = {
                "radius_mean_ft": "final_ring_radius_mean_ft",
                "radius_std_ft": "final_ring_radius_std_ft",
            }.get(key, f"final_{key}")
            out[name] = _opt(getattr(fin[key], how)())
    # None: never measured (no neighbour within the cut-off in any frame, no obstacle).
    out.setdefault("final_min_separation_ft", None)
    out["min_separation_ft"] = None
    out["min_obstacle_clearance_ft"] = None
    if "min_separation_ft" in series:
        out["min_separation_ft"] = _opt(series["min_separation_ft"].min())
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
    return out


def _shape_summary(
    series: pd.DataFrame, fin: pd.DataFrame, target_radius: float, window: float
) -> dict[str, Any]:
    """Band, gap, path-tracking and shape numbers: final window and after convergence."""
    out: dict[str, Any] = {}
    if target_radius > 0:
        out["band_tol_ft"] = band_tolerance(target_radius)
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
    last = last[last["alive"]]
    if last.empty:
        return {}
    c = np.array([last["x"].mean(), last["y"].mean()])
    r = ref.iloc[-1]
    out: dict[str, Any] = {
        "final_centroid_to_center_ft": float(np.hypot(*(c - [r["center_x"], r["center_y"]])))
    }
    if goal is not None:
        out["final_centroid_to_goal_ft"] = float(np.hypot(*(c - np.asarray(goal)[:2])))
    return out


def _limit_summary(series: pd.DataFrame, limits: VehicleLimits | None) -> dict[str, Any]:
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
