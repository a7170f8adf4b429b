"""Reductions of a span of the per-frame series to the numbers of ``metrics.json``."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd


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
