"""Each robot against its group's formation: the band's axes, the formations in force over a
run (:class:`FormationSchedule`), and a robot's radius, bearing and plane offset
(:func:`band_geometry`).

Positions in the formation frame are ``to_frame(p − centre, heading)`` with the reference's
centre and heading. A robot's radius ρ is the in-plane radius for a ring (2D, or a 3D ring in
the plane with normal ``plane_normal``) and the ellipsoidal radius for a shell; its bearing is
taken in its ring's plane, and a 3D ring adds its signed distance from that plane.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from swarmfield.fields.formation import (
    FormationParams,
    formation_radius,
    plane_basis,
    plane_offset,
    ring_radius,
    to_frame,
)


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


def band_tolerance(target_radius: float) -> float:
    """Half-width (ft) of "inside the band": max(0.5 ft, 5 % of the band radius)."""
    return max(0.5, 0.05 * float(target_radius))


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
