"""A :class:`~swarmfield.engine.Model` as the records and arrays the fused step reads.

:class:`Tables` holds, per group, the formation (:data:`~swarmfield.fields.formation.
FORMATION_DTYPE`), vehicle (:data:`~swarmfield.vehicles.base.VEHICLE_DTYPE`) and avoidance
(:data:`~swarmfield.fields.avoidance.AVOIDANCE_DTYPE`) records, the attractive point's record,
the obstacles (as (M, 3) centres) and the state's column map. Robots index them by their
group. Two groups share an avoidance *class* (``cls``) when their avoidance records are equal;
the cell list evaluates a pair once when both robots are of one antisymmetric class.

:func:`reference_rows` tabulates the reference (centre, frame heading with its cosine and sine,
attractive point) per step, or once for a fixed reference.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from swarmfield._jit import table
from swarmfield.fields.attraction import ATTRACTION_DTYPE, attraction_record
from swarmfield.fields.avoidance import AVOIDANCE_DTYPE, avoidance_record, disabled_record
from swarmfield.fields.command import R_ATTRACT, R_COS, R_HEADING, R_SIN, REFERENCE_COLUMNS
from swarmfield.fields.formation import formation_table
from swarmfield.reference import FixedReference, ReferenceState
from swarmfield.vehicles.base import VEHICLE_DTYPE, column_map


class Tables(NamedTuple):
    """What the fused step reads besides the state (one entry per group where it says)."""

    form: np.recarray  # (G,) formation records
    veh: np.recarray  # (G,) vehicle records
    avoid: np.recarray  # (G,) avoidance records (field ``cls``: the avoidance class)
    attract: np.ndarray  # (1,) the attractive point's record
    oc: np.ndarray  # (M, 3) obstacle centres, ft
    orad: np.ndarray  # (M,) obstacle radii, ft
    cmap: np.ndarray  # (12,) FULL_COLUMNS → state column (−1 absent)
    dim: int
    avoid_on: bool  # any group avoids: the cell list runs
    exact: bool  # all pairs (a group with tol = 0, the printed eq. (7), or "allpairs")
    rc: float  # the largest cut-off (ft): the cell size (inf when exact: one cell)
    models: np.ndarray  # empty; its number of dimensions names the vehicle models (see below)


#: ``Tables.models.ndim`` for a swarm of several vehicle models (else 1 + the one model's kind).
MIXED_MODELS = 5


def models_tag(kinds: set[int]) -> np.ndarray:
    """An empty array whose number of dimensions names the swarm's vehicle models: 1 + kind
    for a swarm of one model, :data:`MIXED_MODELS` for several. numba compiles the fused step
    once per array type, so a swarm of trucks gets a step without the other models' code (a
    shorter compilation; the same results)."""
    ndim = 1 + next(iter(kinds)) if len(kinds) == 1 else MIXED_MODELS
    return np.empty((0,) * ndim)


def formation_and_vehicles(model: Any) -> tuple[np.recarray, np.recarray]:
    """The per-group formation and vehicle tables of ``model`` (fixed for the model)."""
    form = formation_table([g.formation for g in model.groups])
    veh = table(VEHICLE_DTYPE, [g.vehicle.record(float(model.dt), model.dim) for g in model.groups])
    return form, veh


def avoidance_table(model: Any, distances: np.ndarray) -> tuple[np.recarray, bool, bool, float]:
    """The per-group avoidance table for these distances D (ft), whether any group avoids,
    whether the sums are exact (all pairs), and the largest cut-off radius (ft)."""
    recs = []
    classes: list[tuple] = []
    exact = False
    on = False
    rc = 0.0
    for k, g in enumerate(model.groups):
        if g.avoidance is None:
            rec = disabled_record(model.dim)
        else:
            on = True
            rec = avoidance_record(g.avoidance, float(distances[k]), model.dim)
            exact |= g.avoidance.exact or g.avoidance.algorithm == "allpairs"
            rc = max(rc, float(rec.rc))
        key = tuple(rec.tolist())
        if key not in classes:
            classes.append(key)
        rec.cls = classes.index(key)
        recs.append(rec)
    if exact:
        rc = math.inf
    tab = table(AVOIDANCE_DTYPE, recs)
    return tab, on, exact, (rc if rc > 0 else 1.0)


def obstacles3(model: Any) -> tuple[np.ndarray, np.ndarray]:
    """Obstacle centres as (M, 3) (z = 0 in 2D) and radii (M,)."""
    c = np.asarray(model.obstacle_centers, dtype=np.float64).reshape(-1, model.dim)
    oc = np.zeros((c.shape[0], 3))
    oc[:, : model.dim] = c
    return oc, np.ascontiguousarray(model.obstacle_radii, dtype=np.float64).reshape(-1)


def reference_row(ref: ReferenceState, out: np.ndarray) -> bool:
    """Fill one reference row (:data:`REFERENCE_COLUMNS`); return whether it has a point."""
    c = np.asarray(ref.center, dtype=np.float64)
    out[: c.size] = c
    h = float(ref.heading)
    out[R_HEADING] = h
    out[R_COS], out[R_SIN] = np.cos(h), np.sin(h)
    if ref.attract is not None:
        a = np.asarray(ref.attract, dtype=np.float64)
        out[6 : 6 + a.size] = a
        out[R_ATTRACT] = 1.0
        return True
    return False


def reference_rows(model: Any, step: int, n: int) -> np.ndarray:
    """(K, 13) reference rows, one per step from ``step`` (K = 1 for a fixed reference)."""
    ref = model.reference
    k = 1 if type(ref) is FixedReference else int(n)
    tab = ref.table((int(step) + np.arange(k)) * model.dt)
    rows = np.zeros((k, len(REFERENCE_COLUMNS)))
    d = tab.center.shape[1]
    rows[:, :d] = tab.center
    rows[:, R_HEADING] = tab.heading
    rows[:, R_COS] = tab.cos
    rows[:, R_SIN] = tab.sin
    if tab.attract is not None:
        have = ~np.isnan(tab.attract).any(axis=1)
        rows[:, 6 : 6 + d] = np.where(have[:, None], tab.attract, 0.0)
        rows[:, R_ATTRACT] = have
    if tab.velocity is not None:
        rows[:, 10 : 10 + d] = tab.velocity
    return rows


def tables(model: Any, distances: np.ndarray, has_attract: bool) -> Tables:
    """The :class:`Tables` of ``model`` for avoidance distances ``distances`` (G,) ft."""
    form, veh = formation_and_vehicles(model)
    avoid, on, exact, rc = avoidance_table(model, distances)
    oc, orad = obstacles3(model)
    attract = table(ATTRACTION_DTYPE, [attraction_record(model.attraction, has_attract)])
    models = models_tag({int(k) for k in veh["kind"]})
    return Tables(form, veh, avoid, attract, oc, orad, column_map(model.columns), model.dim,
                  on, exact, rc, models)  # fmt: skip


def sensing_record(model: Any, sp: Any) -> np.ndarray:
    """The (1,) sensing table of ``model`` (:func:`swarmfield.sensing.sensing_table`).

    The screening slack: a robot's own position now differs from its broadcast by at most its
    travel over the delay (the groups' top speed × delay) plus its noise (6σ per axis).
    """
    from swarmfield.reference import PathReference
    from swarmfield.sensing import sensing_table

    ref = model.reference
    path = type(ref) is PathReference and ref.attract_fixed is None
    vmax = max(float(getattr(g.vehicle, "max_speed", 0.0)) for g in model.groups)
    slack = vmax * sp.delay_steps * float(model.dt) + 6.0 * sp.noise * math.sqrt(model.dim)
    return sensing_table(
        sp,
        lead=float(ref.lead) if path else 0.0,
        attract_moving=bool(getattr(ref, "attract_moving", False)),
        path=path,
        slack=slack,
        dt=float(model.dt),
    )
