"""Recovery after events: pure functions over a recording and the list of events.

For each event (a loss, an addition, a scatter, a parameter change) the recording is measured
against the formation in force after it (its own ring radius r* where S_in = S_out, its own
band shape), frame by frame, up to the next event:

- band error: RMS over the live robots of ρ − r*, ρ the band radius of
  :func:`swarmfield.fields.formation.formation_radius` in the formation frame, each robot
  against its own group's formation (in-plane radius for a ring, ellipsoidal for a shell);
- gap ratio: largest / smallest gap between neighbours along the band, measured in arc length
  in the ring's plane (on a circle, the ratio of angular gaps; on an ellipse, even spacing
  reads 1 too); on a shell, the largest / smallest nearest-neighbour distance;
- min separation: the least distance between two live robots (exact nearest neighbours, 2D
  or 3D).

The formation is *back within tolerance* at the first frame after which, until the next event,
every frame has band error ≤ ``band_tol`` ft and gap ratio < ``ratio_tol``; the recovery time is
that frame's time minus the event's. Peak errors and the min separation are taken over the
transition (from the event to recovery, or to the next event when it does not recover).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from swarmfield.fields.formation import FormationParams, plane_basis
from swarmfield.metrics import (
    FormationSchedule,
    band_geometry,
    group_index,
    nn_distances,
)
from swarmfield.metrics.series import frame_slices
from swarmfield.scenario.build import build_formation
from swarmfield.scenario.schema import Event, Scenario
from swarmfield.scenario.timeline import base_params, timeline

#: Default tolerances: band error (ft) and largest/smallest gap.
BAND_TOL_FT = 0.6
RATIO_TOL = 1.5


# -- per frame ----------------------------------------------------------------------------------


def band_coordinate(local: np.ndarray, params: FormationParams) -> np.ndarray:
    """Arc length along the band, as a fraction of its perimeter in [0, 1), of each robot at
    frame-local offsets ``local`` (n, 2), or (n, 3) for a 3D ring (projected into its plane):
    the band point on the robot's scaled bearing."""
    q = np.asarray(local, dtype=np.float64)
    if q.shape[1] == 3:
        e1, e2, _ = plane_basis(params.plane_normal)
        q = np.stack([q @ e1, q @ e2], axis=1)
    w = np.asarray(params.widths[:2], dtype=np.float64)
    s = np.sqrt(w / w.min())  # scaled coordinates: the band ρ = r* is a circle there
    if params.radius == "euclidean":
        s = np.ones(2)
    theta = np.arctan2(q[:, 1] * s[1], q[:, 0] * s[0])
    grid = np.linspace(-np.pi, np.pi, 1025)
    speed = np.hypot(np.sin(grid) / s[0], np.cos(grid) / s[1])  # |d(band point)/dθ| / r*
    arc = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(grid))])
    return np.interp(theta, grid, arc / arc[-1]) % 1.0


def gap_ratio(coord: np.ndarray) -> float:
    """Largest / smallest gap between consecutive band coordinates (fractions of a turn).

    1 for even spacing; inf when two robots share a bearing; nan for fewer than 2 robots.
    """
    c = np.sort(np.asarray(coord, dtype=np.float64) % 1.0)
    if c.size < 2:
        return float("nan")
    gaps = np.diff(np.concatenate([c, [c[0] + 1.0]]))
    small = gaps.min()
    return float(gaps.max() / small) if small > 0 else float("inf")


def min_separation(xy: np.ndarray) -> float:
    """Least distance (ft) between two of the points ``xy`` (n, 2) or (n, 3); inf for n < 2."""
    d = nn_distances(xy)
    return float(d.min()) if d.size else float("inf")


def frame_recovery(
    xy: np.ndarray,
    center: np.ndarray,
    heading: float,
    params: FormationParams | Sequence[FormationParams],
    target: float | Sequence[float],
    group: np.ndarray | None = None,
) -> dict[str, float]:
    """Band error, mean radius and radius error, gap ratio and min separation of the live
    robots at ``xy`` (n, d), each against its group's formation (``params[group[i]]`` with
    band radius ``target[group[i]]``; one formation: every robot's)."""
    forms = [params] if isinstance(params, FormationParams) else list(params)
    targets = np.broadcast_to(np.asarray(target, dtype=np.float64).reshape(-1), (len(forms),))
    n = xy.shape[0]
    g = np.zeros(n, np.int64) if group is None else np.asarray(group, dtype=np.int64)
    pool = targets[g] if n else targets
    out = {"alive_count": float(n), "ring_radius_target_ft": float(np.mean(pool))}
    if n == 0:
        out.update(
            radius_mean_ft=np.nan,
            radius_error_ft=np.nan,
            band_error_ft=np.nan,
            gap_ratio=np.nan,
            min_separation_ft=np.inf,
        )
        return out
    geo = band_geometry(xy, center, heading, forms, targets, g)
    err = geo.rho - geo.target
    out["radius_mean_ft"] = float(geo.rho.mean())
    out["radius_error_ft"] = float(err.mean())
    out["band_error_ft"] = float(np.sqrt(np.mean(err**2)))
    ring = ~geo.shell
    if ring.any():
        coord = np.empty(n)
        for k, f in enumerate(forms):
            rows = np.flatnonzero((g == k) & ring)
            if rows.size:
                coord[rows] = band_coordinate(geo.local[rows], f)
        out["gap_ratio"] = gap_ratio(coord[ring])
    else:  # a shell: its robots' nearest-neighbour distances, largest over smallest
        nn = nn_distances(xy)
        out["gap_ratio"] = float(nn.max() / nn.min()) if nn.size and nn.min() > 0 else np.nan
    out["min_separation_ft"] = min_separation(xy)
    return out


# -- the event timeline -------------------------------------------------------------------------


def formation_schedule(
    scenario: Scenario, events: Sequence[Event] | None = None, group: int | str = 0
) -> FormationSchedule:
    """The formations of group ``group`` (index or name; the first by default) in force over
    a run: the scenario's from the start, then the one after each event (from the step it is
    applied at), with their band radii r*."""
    k = group if isinstance(group, int) else scenario.swarm.group_names.index(group)
    tl = timeline(scenario, events)
    starts = (-np.inf, *(t for t, _, _ in tl))
    forms = (
        build_formation(base_params(scenario), k),
        *(build_formation(p, k) for _, _, p in tl),
    )
    return FormationSchedule(starts, forms)


def formation_schedules(
    scenario: Scenario, events: Sequence[Event] | None = None
) -> dict[str, FormationSchedule]:
    """:func:`formation_schedule` of every group, keyed by name in the groups' order (one
    group named "default" for a plain ``[swarm]``)."""
    return {
        name: formation_schedule(scenario, events, k)
        for k, name in enumerate(scenario.swarm.group_names)
    }


def event_times(scenario: Scenario, events: Sequence[Event] | None = None) -> list[float]:
    """When each event was applied (s), in time order: for marking plots."""
    return [t for t, _, _ in timeline(scenario, events)]


def event_kind(event: Event) -> str:
    """``"remove"``, ``"remove_group"``, ``"add"``, ``"scatter"``, ``"set"`` or a
    ``+``-joined combination."""
    kinds = ("remove", "remove_group", "add", "scatter", "set")
    parts = [k for k in kinds if getattr(event, k, None) is not None]
    return "+".join(parts)


# -- over a recording ---------------------------------------------------------------------------


def recovery_series(
    traj_df: pd.DataFrame,
    ref_df: pd.DataFrame,
    scenario: Scenario,
    *,
    events: Sequence[Event] | None = None,
) -> pd.DataFrame:
    """:func:`frame_recovery` of every recorded frame, each robot against its group's
    formation then in force.

    Index t (s); columns alive_count, ring_radius_target_ft, radius_mean_ft, radius_error_ft,
    band_error_ft, gap_ratio, min_separation_ft and ``segment`` (index of the last event
    applied, −1 before).
    """
    traj = traj_df.sort_values(["t", "robot"], kind="stable")
    schedules = list(formation_schedules(scenario, events).values())
    names = list(scenario.swarm.group_names)
    g_all = group_index(traj, names)
    ref = ref_df.drop_duplicates("t").set_index("t")
    dim = 3 if "z" in traj else 2
    cols = ["center_x", "center_y", "center_z"][:dim]
    if dim == 3 and "center_z" not in ref:
        ref = ref.assign(center_z=0.0)
    t_all = traj["t"].to_numpy()
    pos = traj[["x", "y", "z"][:dim]].to_numpy(dtype=np.float64)
    alive = traj["alive"].to_numpy().astype(bool)
    row_of = {t: k for k, t in enumerate(ref.index.to_numpy(dtype=np.float64))}
    centres = ref[cols].to_numpy(dtype=np.float64)
    headings = ref["heading"].to_numpy(dtype=np.float64)
    rows = []
    for t, sl in frame_slices(t_all):
        seg = schedules[0].index(t)  # 0 = before any event (the same for every group)
        j = row_of[t]
        a = alive[sl]
        m = frame_recovery(
            pos[sl][a],
            centres[j],
            float(headings[j]),
            [s.params[seg] for s in schedules],
            [s.targets[seg] for s in schedules],
            g_all[sl][a],
        )
        m["t"], m["segment"] = t, seg - 1
        rows.append(m)
    return pd.DataFrame(rows).set_index("t") if rows else pd.DataFrame()


def _finite(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def _nanmax(a: np.ndarray) -> float:
    """Largest value ignoring nan (inf counts); nan when there is none."""
    a = a[~np.isnan(a)]
    return float(a.max()) if a.size else float("nan")


def _radius_error(rows: pd.DataFrame) -> np.ndarray:
    """Mean ρ − r* per frame (each robot against its own r*)."""
    if "radius_error_ft" in rows:
        return rows["radius_error_ft"].to_numpy(dtype=np.float64)
    return (rows["radius_mean_ft"] - rows["ring_radius_target_ft"]).to_numpy(dtype=np.float64)


def event_recovery(
    series: pd.DataFrame,
    t_event: float,
    t_next: float,
    *,
    band_tol: float = BAND_TOL_FT,
    ratio_tol: float = RATIO_TOL,
) -> dict[str, Any]:
    """Recovery of one event applied at ``t_event`` s, over frames before ``t_next`` s."""
    t = series.index.to_numpy()
    w = series[(t >= t_event - 1e-9) & (t < t_next - 1e-9)]
    out: dict[str, Any] = {"at_s": t_event, "window_end_s": min(t_next, float(t[-1]))}
    if w.empty:
        out.update(recovered=False, recovery_time_s=None)
        return out
    ratio = w["gap_ratio"].fillna(1.0).to_numpy()  # fewer than two robots: nothing to space
    band = w["band_error_ft"].fillna(0.0).to_numpy()  # no robot left: nothing to form
    ok = (band <= band_tol) & (ratio < ratio_tol)
    bad = np.flatnonzero(~ok)
    recovered = bool(ok[-1])
    k = 0 if bad.size == 0 else int(bad[-1]) + 1  # first frame of the final run within tolerance
    tr = w.iloc[: k + 1] if recovered else w
    err = tr["ring_radius_target_ft"].to_numpy()
    out.update(
        recovered=recovered,
        recovery_time_s=round(float(w.index[k] - t_event), 6) if recovered else None,
        alive_count=int(w["alive_count"].iloc[0]),
        ring_radius_target_ft=float(err[0]),
        peak_band_error_ft=_nanmax(tr["band_error_ft"].to_numpy()),
        peak_radius_error_ft=_nanmax(np.abs(_radius_error(tr))),
        peak_gap_ratio=_nanmax(tr["gap_ratio"].to_numpy()),
        min_separation_ft=_finite(float(tr["min_separation_ft"].min())),
        final_band_error_ft=float(w["band_error_ft"].iloc[-1]),
        final_radius_error_ft=float(_radius_error(w)[-1]),
        final_gap_ratio=float(w["gap_ratio"].iloc[-1]),
    )
    return {key: _finite(v) if isinstance(v, float) else v for key, v in out.items()}


def recovery_metrics(
    traj_df: pd.DataFrame,
    ref_df: pd.DataFrame,
    scenario: Scenario,
    ring_radius: float | None = None,
    *,
    events: Sequence[Event] | None = None,
    band_tol: float = BAND_TOL_FT,
    ratio_tol: float = RATIO_TOL,
) -> dict[str, Any]:
    """The ``recovery`` entry of ``metrics.json``: one dict per event, in time order.

    ``ring_radius`` is accepted for symmetry with :func:`swarmfield.metrics.summarize`; each
    event is measured against the ring radius of the formation in force after it. Returns
    ``{}`` for a scenario without events.
    """
    tl = timeline(scenario, events)
    if not tl:
        return {}
    series = recovery_series(traj_df, ref_df, scenario, events=events)
    if series.empty:
        return {}
    ends = [t for t, _, _ in tl[1:]] + [np.inf]
    per_event = []
    for k, ((t, e, _), t_next) in enumerate(zip(tl, ends, strict=True)):
        row = {"index": k, "kind": event_kind(e)}
        row.update(event_recovery(series, t, t_next, band_tol=band_tol, ratio_tol=ratio_tol))
        per_event.append(row)
    done = [r["recovery_time_s"] for r in per_event if r["recovered"]]
    return {
        "recovery": {
            "band_tolerance_ft": band_tol,
            "gap_ratio_tolerance": ratio_tol,
            "all_recovered": all(r["recovered"] for r in per_event),
            "max_recovery_time_s": max(done) if len(done) == len(per_event) else None,
            "events": per_event,
        }
    }
