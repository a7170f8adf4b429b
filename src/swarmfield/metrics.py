"""Metrics: pure functions over a recording (arrays or DataFrames in, numbers out).

:func:`frame_metrics` measures one recorded instant; :func:`time_series` applies it to every
frame of a trajectory; :func:`summarize` reduces a series and a trajectory to the numbers of
``metrics.json``. Every key carries its unit in its name (``_ft``, ``_deg``, ``_s``, ``_ft_s``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from swarmfield.fields.formation import FormationParams, formation_radius, to_frame


def angular_gaps(angles: np.ndarray) -> np.ndarray:
    """Gaps (rad) between consecutive bearings around the circle; sums to 2π. Empty for n < 2."""
    a = np.sort(np.mod(np.asarray(angles, dtype=np.float64), 2.0 * np.pi))
    if a.size < 2:
        return np.zeros(0)
    return np.diff(np.concatenate([a, [a[0] + 2.0 * np.pi]]))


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
) -> dict[str, float]:
    """Metrics of one instant for the live robots at ``xy`` (n, 2) ft."""
    n = xy.shape[0]
    out: dict[str, float] = {"alive_count": float(n)}
    if n == 0:
        return out
    local = to_frame(xy - center, heading)
    rho = formation_radius(local, params)
    out["radius_mean_ft"] = float(rho.mean())
    out["radius_std_ft"] = float(rho.std())
    out["band_error_rms_ft"] = float(np.sqrt(np.mean((rho - target_radius) ** 2)))
    out["centroid_offset_ft"] = float(np.hypot(*(xy.mean(axis=0) - center)))
    # Bearings in the formation's scaled coordinates: even spacing on the band, ellipse or not.
    w = np.asarray(params.widths, dtype=np.float64)
    scaled = local * np.sqrt(w / w.min())
    gaps = angular_gaps(np.arctan2(scaled[:, 1], scaled[:, 0]))
    if gaps.size:
        out["angular_gap_min_deg"] = float(np.degrees(gaps.min()))
        out["angular_gap_max_deg"] = float(np.degrees(gaps.max()))
        out["angular_gap_ratio"] = float(gaps.max() / max(gaps.min(), 1e-12))
    if nearest is not None and n > 1:
        out["min_separation_ft"] = float(np.min(nearest))
    if clearance is not None:
        out["min_clearance_ft"] = float(np.min(clearance))
    if speed is not None:
        out["speed_max_ft_s"] = float(np.max(speed))
        out["speed_mean_ft_s"] = float(np.mean(speed))
    return out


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


def time_series(
    traj: pd.DataFrame, ref: pd.DataFrame, params: FormationParams, target_radius: float
) -> pd.DataFrame:
    """:func:`frame_metrics` for every recorded instant; one row per t."""
    ref_by_t = ref.set_index("t")
    cols = {c: traj[c].to_numpy() for c in ("x", "y", "speed", "alive", "nearest", "clearance")}
    rows = []
    for t, sl in _frames(traj):
        alive = cols["alive"][sl]
        xy = np.stack([cols["x"][sl][alive], cols["y"][sl][alive]], axis=1)
        r = ref_by_t.loc[t]
        m = frame_metrics(
            xy,
            np.array([r["center_x"], r["center_y"]]),
            float(r["heading"]),
            params,
            target_radius,
            nearest=cols["nearest"][sl][alive],
            clearance=cols["clearance"][sl][alive],
            speed=cols["speed"][sl][alive],
        )
        m["t"] = t
        rows.append(m)
    return pd.DataFrame(rows).set_index("t") if rows else pd.DataFrame()


def per_robot_window(traj: pd.DataFrame, ref: pd.DataFrame, t0: float) -> pd.DataFrame:
    """Per live robot over t ≥ t0: radius range (ft) and mean angular rate (rad/s)."""
    w = traj[(traj["t"] >= t0 - 1e-9) & traj["alive"]]
    if w.empty:
        return pd.DataFrame(columns=["radius_range_ft", "angular_rate_rad_s"])
    r = ref.set_index("t").loc[w["t"], ["center_x", "center_y"]].to_numpy()
    dx = w["x"].to_numpy() - r[:, 0]
    dy = w["y"].to_numpy() - r[:, 1]
    d = pd.DataFrame(
        {
            "robot": w["robot"].to_numpy(),
            "t": w["t"].to_numpy(),
            "r": np.hypot(dx, dy),
            "th": np.arctan2(dy, dx),
        }
    )

    def one(g: pd.DataFrame) -> pd.Series:
        th = np.unwrap(g["th"].to_numpy())
        span = g["t"].iloc[-1] - g["t"].iloc[0]
        rate = (th[-1] - th[0]) / span if span > 0 else 0.0
        return pd.Series(
            {"radius_range_ft": g["r"].max() - g["r"].min(), "angular_rate_rad_s": rate}
        )

    return d.groupby("robot", sort=True)[["t", "r", "th"]].apply(one)


def summarize(
    series: pd.DataFrame,
    traj: pd.DataFrame,
    ref: pd.DataFrame,
    *,
    target_radius: float,
    window: float = 10.0,
) -> dict[str, Any]:
    """The numbers of ``metrics.json``: the final ``window`` s and extremes over the run."""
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
            out[name] = float(getattr(fin[key], how)())
    if "min_separation_ft" in series:
        out["min_separation_ft"] = float(series["min_separation_ft"].min())
    if "min_clearance_ft" in series:
        out["min_obstacle_clearance_ft"] = float(series["min_clearance_ft"].min())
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
    return out
