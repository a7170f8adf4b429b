"""The formation's reference: a virtual centre, its heading and the attractive point.

The centre is a virtual point (Sec. III-D: "a shift in the center of the swarm"), never the
robots' centroid: a centroid-based centre makes the fields chase the swarm (ERRATA). It is either
fixed (circling a point) or moved along a polyline of waypoints at a constant speed; the
attractive point of eq. (12)–(14) lies ``lead`` ft further along the same path.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class ReferenceState:
    """Where the formation is at one instant."""

    center: FloatArray  # (d,) ft
    heading: float  # rad, orientation of the formation frame
    attract: FloatArray | None  # (d,) ft, or None when there is no attractive point


@dataclass(frozen=True, slots=True)
class ReferenceTable:
    """The reference at K instants: centres (K, d), headings, their cosines and sines (K,),
    attractive points (K, d) or None, and the centre's velocity (K, d) ft/s."""

    center: FloatArray
    heading: FloatArray
    cos: FloatArray
    sin: FloatArray
    attract: FloatArray | None
    velocity: FloatArray | None = None

    def row(self, j: int) -> ReferenceState:
        """Instant j as a :class:`ReferenceState` (attract None where it is NaN: none then)."""
        a = None if self.attract is None else self.attract[j].copy()
        if a is not None and np.isnan(a).any():
            a = None
        return ReferenceState(self.center[j].copy(), float(self.heading[j]), a)


@dataclass(frozen=True, slots=True)
class FixedReference:
    """A centre held still (circling a point, eq. (15))."""

    center: tuple[float, ...]
    heading: float = 0.0
    attract: tuple[float, ...] | None = None

    def table(self, times: FloatArray) -> ReferenceTable:
        """The reference at ``times`` (K,) s (the same at every time)."""
        k = np.asarray(times).size
        c = np.tile(np.asarray(self.center, dtype=np.float64), (k, 1))
        h = np.full(k, float(self.heading))
        a = None if self.attract is None else np.tile(np.asarray(self.attract, float), (k, 1))
        return ReferenceTable(c, h, np.full(k, np.cos(self.heading)),
                              np.full(k, np.sin(self.heading)), a, np.zeros_like(c))  # fmt: skip

    def at(self, t: float) -> ReferenceState:
        """The reference at time ``t`` s (the same for every t)."""
        return self.table(np.array([t])).row(0)


@lru_cache(maxsize=32)
def _geometry(waypoints: tuple[tuple[float, ...], ...]):
    """Waypoints (M, d), segments (M−1, d), cumulative arc length (M,), and each segment's
    heading (its direction in the x–y plane, rad) with its cosine and sine (M−1,)."""
    w = np.asarray(waypoints, dtype=np.float64)
    seg = np.diff(w, axis=0)
    length = np.sqrt(np.einsum("mk,mk->m", seg, seg))
    heading = np.arctan2(seg[:, 1], seg[:, 0])
    for a in (w, seg, length, heading):
        a.setflags(write=False)
    cum = np.concatenate(([0.0], np.cumsum(length)))
    return w, seg, cum, heading, np.cos(heading), np.sin(heading)


@dataclass(frozen=True, slots=True)
class PathReference:
    """A centre moving along ``waypoints`` (M, d) ft at ``speed`` ft/s after waiting ``start`` s.

    It stops at the last waypoint. The heading is the direction of the current segment in the
    x–y plane (kept from the last segment after arrival); with ``orient`` false it stays at
    ``heading0``. The attractive point lies ``lead`` ft further along the path; with
    ``attract_moving`` only while the centre moves (waiting at the first waypoint or arrived
    at the last it circles a point, eq. (15), with no attractive point).
    """

    waypoints: tuple[tuple[float, ...], ...]
    speed: float
    lead: float = 5.0
    start: float = 0.0
    orient: bool = True
    heading0: float = 0.0
    attract_fixed: tuple[float, ...] | None = None
    attract_moving: bool = False

    @property
    def length(self) -> float:
        """Total path length (ft)."""
        return float(_geometry(self.waypoints)[2][-1])

    def points(self, s: FloatArray) -> tuple[FloatArray, IntArray]:
        """Positions (K, d) at arc lengths ``s`` (K,) ft (clamped to the path) and the index
        of each one's segment."""
        w, seg, cum, *_ = _geometry(self.waypoints)
        s = np.clip(np.asarray(s, dtype=np.float64), 0.0, cum[-1])
        k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, seg.shape[0] - 1)
        frac = (s - cum[k]) / (cum[k + 1] - cum[k])
        return w[k] + frac[:, None] * seg[k], k

    def point_at(self, s: float) -> tuple[FloatArray, float]:
        """Position and segment heading at arc length ``s`` (clamped to the path)."""
        p, k = self.points(np.array([s]))
        return p[0], float(_geometry(self.waypoints)[3][k[0]])

    def table(self, times: FloatArray) -> ReferenceTable:
        """The reference at ``times`` (K,) s, vectorised; each instant is the same whatever
        other instants are asked with it."""
        t = np.asarray(times, dtype=np.float64).reshape(-1)
        s = self.speed * np.maximum(0.0, t - self.start)
        center, k = self.points(s)
        _, _, _, head, cos, sin = _geometry(self.waypoints)
        if self.orient:
            h, c, sn = head[k], cos[k], sin[k]
        else:
            h = np.full(t.size, float(self.heading0))
            c = np.full(t.size, np.cos(self.heading0))
            sn = np.full(t.size, np.sin(self.heading0))
        if self.attract_fixed is not None:
            attract = np.tile(np.asarray(self.attract_fixed, dtype=np.float64), (t.size, 1))
        else:
            attract, _ = self.points(s + self.lead)
        moving = (t > self.start) & (s < self.length)
        if self.attract_moving and not moving.all():
            attract = np.where(moving[:, None], attract, np.nan)
        w, seg, cum, *_ = _geometry(self.waypoints)
        _, k = self.points(s)
        unit = seg[k] / (cum[k + 1] - cum[k])[:, None]
        velocity = np.where(moving[:, None], self.speed * unit, 0.0)
        return ReferenceTable(center, h, c, sn, attract, velocity)

    def at(self, t: float) -> ReferenceState:
        """The reference at time ``t`` s."""
        return self.table(np.array([t])).row(0)


Reference = FixedReference | PathReference
