"""A whole recording: :func:`time_series` applies :func:`~.frame.frame_metrics` to every frame
(:func:`group_series`: to each group's robots alone)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from swarmfield.fields.formation import (
    FormationParams,
)
from swarmfield.metrics.band import Formations, FormationSchedule, as_schedules, group_index
from swarmfield.metrics.decentralised import estimate_columns, estimate_errors
from swarmfield.metrics.frame import STEER_LIMIT_TOL, VehicleLimits, frame_metrics, steer_estimate

# -- a whole recording ---------------------------------------------------------------------------


def frame_slices(t: np.ndarray):
    """(t, slice) for each recorded instant of rows sorted by time ``t`` (as recorded)."""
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
    A trajectory with the robots' estimates of the centre (``center_est_x``, …) adds
    ``center_estimate_error_max_ft`` and ``center_estimate_error_mean_ft``
    (:func:`~.decentralised.estimate_errors`, over the live robots).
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
    est_cols = estimate_columns(traj)
    est = traj[est_cols].to_numpy(dtype=np.float64) if est_cols else None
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
    for t, sl in frame_slices(traj["t"].to_numpy()):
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
        if est is not None:
            m.update(estimate_errors(est[sl][alive], centres[j]))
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
