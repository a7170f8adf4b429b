"""Decentralised swarms: how well the robots know the centre, and the leader's handovers.

With ``sensing.center = "estimated"`` the trajectory holds each robot's estimate of the
formation centre (``center_est_x``, ``center_est_y``, + ``center_est_z``) and the reference
the leader's id (``leader``). :func:`estimate_errors` measures one instant (the distance of
each live robot's estimate from the true, virtual centre); :func:`estimate_summary` and
:func:`leader_handovers` give the numbers of ``metrics.json``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from swarmfield.metrics.frame import converge_time
from swarmfield.metrics.window import _opt

#: "Within tolerance" for an estimate of the centre (ft).
ESTIMATE_TOL_FT = 1.0
#: After a handover the formation is back when its band error is within this factor of its
#: value before the loss.
HANDOVER_RATIO = 1.5
#: The band error "before the loss" is its mean over this many seconds before it (s).
PRE_LOSS_WINDOW_S = 5.0
#: Trajectory columns of the estimates, by dimension.
ESTIMATE_COLUMNS = ("center_est_x", "center_est_y", "center_est_z")


def estimate_columns(traj: pd.DataFrame) -> list[str]:
    """The estimate columns ``traj`` holds (empty when the centre is not estimated)."""
    dim = 3 if "z" in traj else 2
    cols = list(ESTIMATE_COLUMNS[:dim])
    return cols if all(c in traj for c in cols) else []


def estimate_errors(est: np.ndarray, center: np.ndarray) -> dict[str, float]:
    """Distance (ft) of each estimate ``est`` (n, d) from the true centre ``center`` (d,):
    ``center_estimate_error_max_ft`` and ``center_estimate_error_mean_ft`` over the n robots
    (nothing for n = 0)."""
    e = np.asarray(est, dtype=np.float64)
    if e.shape[0] == 0:
        return {}
    c = np.asarray(center, dtype=np.float64)[: e.shape[1]]
    err = np.linalg.norm(e - c, axis=1)
    return {
        "center_estimate_error_max_ft": float(err.max()),
        "center_estimate_error_mean_ft": float(err.mean()),
    }


def estimate_summary(
    series: pd.DataFrame, window: float = 10.0, tol: float = ESTIMATE_TOL_FT
) -> dict[str, Any]:
    """How well the robots know the centre (nothing for a run whose centre is shared):

    - ``final_center_estimate_error_max_ft``: the largest error of any live robot over the
      final ``window`` s; ``final_center_estimate_error_mean_ft``: the robots' mean, averaged;
    - ``center_estimate_within_1ft_s``: the time from which every live robot's estimate stays
      within ``tol`` ft of the centre to the end (None when that never happens);
    - ``center_estimate_tolerance_ft``: ``tol``.
    """
    if series.empty or "center_estimate_error_max_ft" not in series:
        return {}
    t = series.index.to_numpy(dtype=np.float64)
    fin = series[t >= t.max() - window - 1e-9]
    worst = series["center_estimate_error_max_ft"].to_numpy(dtype=np.float64)
    return {
        "center_estimate_tolerance_ft": tol,
        "final_center_estimate_error_max_ft": _opt(fin["center_estimate_error_max_ft"].max()),
        "final_center_estimate_error_mean_ft": _opt(fin["center_estimate_error_mean_ft"].mean()),
        "center_estimate_within_1ft_s": converge_time(t, worst, tol),
    }


def _leaders(ref: pd.DataFrame) -> tuple[np.ndarray, np.ndarray] | None:
    """(t, leader id with NaN for none) per recorded instant; None without a leader."""
    if "leader" not in ref:
        return None
    r = ref.drop_duplicates("t").sort_values("t")
    ids = pd.to_numeric(r["leader"]).to_numpy(dtype=np.float64, na_value=np.nan)
    if np.isnan(ids).all():
        return None
    return r["t"].to_numpy(dtype=np.float64), ids


def _id(v: float) -> int | None:
    return None if np.isnan(v) else int(v)


def leader_handovers(
    series: pd.DataFrame,
    ref: pd.DataFrame,
    *,
    dt: float,
    event_times: Sequence[float] = (),
    ratio: float = HANDOVER_RATIO,
    pre_window: float = PRE_LOSS_WINDOW_S,
) -> dict[str, Any]:
    """The leader's handovers, from the reference's ``leader`` column (nothing without one).

    A handover is a change of the leader between two recorded instants. Its time ``t_s`` is
    the last event applied after the first of them and at or before the second (the loss;
    ``event_times`` in s), else the second instant; ``steps`` is the number of steps of
    ``dt`` s from the loss to the first recorded instant that names the new leader (an upper
    bound of the delay when the loss falls between recorded instants; 0: the new leader drives
    the very first step after the loss). The formation's recovery: with ``pre`` the mean band
    error (``band_error_rms_ft`` of ``series``) over the ``pre_window`` s before the loss
    (from the previous event at most), it is back at the first instant from which the band
    error stays ≤ ``ratio`` × ``pre`` up to the next event or the end; ``recovery_time_s`` is
    that instant minus the loss (None when it never is back).

    Returns ``leader_handovers`` (one dict per handover: t_s, from_id, to_id (None: no leader
    left), steps, recorded_at_s, pre_loss_band_error_rms_ft, band_error_threshold_ft,
    peak_band_error_rms_ft, recovered, recovery_time_s), ``leader_handover_count``,
    ``leader_handover_steps_max``, ``leader_handover_recovery_time_max_s`` (None unless
    every handover recovered), ``leader_first`` and ``leader_last`` (ids).
    """
    got = _leaders(ref)
    if got is None:
        return {}
    t, ids = got
    events = np.sort(np.asarray(list(event_times), dtype=np.float64))
    has_band = not series.empty and "band_error_rms_ft" in series
    st = series.index.to_numpy(dtype=np.float64) if has_band else np.zeros(0)
    band = series["band_error_rms_ft"].to_numpy(dtype=np.float64) if has_band else np.zeros(0)
    same = (ids[1:] == ids[:-1]) | (np.isnan(ids[1:]) & np.isnan(ids[:-1]))
    out = []
    for j in np.flatnonzero(~same) + 1:
        before = events[(events > t[j - 1] + 1e-9) & (events <= t[j] + 1e-9)]
        t_loss = float(before[-1]) if before.size else float(t[j])
        earlier = events[events < t_loss - 1e-9]
        later = events[events > t_loss + 1e-9]
        a = max(t_loss - pre_window, float(earlier[-1]) if earlier.size else -np.inf)
        b = float(later[0]) if later.size else np.inf
        entry: dict[str, Any] = {
            "t_s": t_loss,
            "from_id": _id(ids[j - 1]),
            "to_id": _id(ids[j]),
            "steps": int(round((t[j] - t_loss) / dt)),
            "recorded_at_s": float(t[j]),
        }
        pre = band[(st >= a - 1e-9) & (st < t_loss - 1e-9)]
        after = (st >= t_loss - 1e-9) & (st < b - 1e-9)
        entry.update(_recovery(st[after], band[after], t_loss, pre, ratio))
        out.append(entry)
    times = [e["recovery_time_s"] for e in out]
    return {
        "leader_first": _id(ids[0]),
        "leader_last": _id(ids[-1]),
        "leader_handover_count": len(out),
        "leader_handover_steps_max": max((e["steps"] for e in out), default=None),
        "leader_handover_recovery_time_max_s": (
            max(times) if out and all(v is not None for v in times) else None
        ),
        "leader_handovers": out,
    }


def _recovery(
    t: np.ndarray, band: np.ndarray, t_loss: float, pre: np.ndarray, ratio: float
) -> dict[str, Any]:
    """The recovery entries of one handover (see :func:`leader_handovers`)."""
    pre_v = _opt(np.mean(pre)) if pre.size else None
    out: dict[str, Any] = {
        "pre_loss_band_error_rms_ft": pre_v,
        "band_error_threshold_ft": None if pre_v is None else ratio * pre_v,
        "peak_band_error_rms_ft": _opt(np.nanmax(band)) if band.size else None,
        "recovered": False,
        "recovery_time_s": None,
    }
    if pre_v is None or band.size == 0:
        return out
    ok = np.isfinite(band) & (band <= ratio * pre_v)
    if ok[-1]:
        bad = np.flatnonzero(~ok)
        k = 0 if bad.size == 0 else int(bad[-1]) + 1
        out["recovered"] = True
        out["recovery_time_s"] = round(float(t[k] - t_loss), 6)
        out["peak_band_error_rms_ft"] = _opt(np.nanmax(band[: k + 1]))
    return out
