"""Band numbers while the reference centre holds still and while it moves (a path)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from swarmfield.metrics.frame import converge_time
from swarmfield.metrics.window import _reduce

#: The reference centre "moves" in a frame when it goes faster than this (ft/s).
MOVING_SPEED = 1e-6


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
