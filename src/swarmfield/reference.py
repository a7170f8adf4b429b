"""The formation's reference: a virtual centre, its heading and the attractive point.

The centre is a virtual point (Sec. III-D: "a shift in the center of the swarm"), never the
robots' centroid: a centroid-based centre makes the fields chase the swarm (ERRATA). It is either
fixed (circling a point) or moved along a polyline of waypoints at a constant speed; the
attractive point of eq. (12)–(14) lies ``lead`` ft further along the same path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class ReferenceState:
    """Where the formation is at one instant."""

    center: FloatArray  # (d,) ft
    heading: float  # rad, orientation of the formation frame
    attract: FloatArray | None  # (d,) ft, or None when there is no attractive point


@dataclass(frozen=True, slots=True)
class FixedReference:
    """A centre held still (circling a point, eq. (15))."""

    center: tuple[float, ...]
    heading: float = 0.0
    attract: tuple[float, ...] | None = None

    def at(self, t: float) -> ReferenceState:
        """The reference at time ``t`` s (the same for every t)."""
        a = None if self.attract is None else np.asarray(self.attract, dtype=np.float64)
        return ReferenceState(np.asarray(self.center, dtype=np.float64), self.heading, a)


@dataclass(frozen=True, slots=True)
class PathReference:
    """A centre moving along ``waypoints`` (M, 2) ft at ``speed`` ft/s after waiting ``start`` s.

    It stops at the last waypoint. The heading is the direction of the current segment (kept
    from the last segment after arrival); with ``orient`` false it stays at ``heading0``.
    """

    waypoints: tuple[tuple[float, ...], ...]
    speed: float
    lead: float = 5.0
    start: float = 0.0
    orient: bool = True
    heading0: float = 0.0
    attract_fixed: tuple[float, ...] | None = None

    def _geometry(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        w = np.asarray(self.waypoints, dtype=np.float64)
        seg = np.diff(w, axis=0)
        length = np.sqrt(np.einsum("mk,mk->m", seg, seg))
        return w, seg, np.concatenate(([0.0], np.cumsum(length)))

    @property
    def length(self) -> float:
        """Total path length (ft)."""
        return float(self._geometry()[2][-1])

    def point_at(self, s: float) -> tuple[FloatArray, float]:
        """Position and segment heading at arc length ``s`` (clamped to the path)."""
        w, seg, cum = self._geometry()
        s = float(np.clip(s, 0.0, cum[-1]))
        k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, seg.shape[0] - 1))
        frac = (s - cum[k]) / (cum[k + 1] - cum[k])
        return w[k] + frac * seg[k], float(np.arctan2(seg[k, 1], seg[k, 0]))

    def at(self, t: float) -> ReferenceState:
        """The reference at time ``t`` s."""
        s = self.speed * max(0.0, t - self.start)
        center, heading = self.point_at(s)
        if self.attract_fixed is not None:
            attract = np.asarray(self.attract_fixed, dtype=np.float64)
        else:
            attract, _ = self.point_at(s + self.lead)
        return ReferenceState(center, heading if self.orient else self.heading0, attract)


Reference = FixedReference | PathReference
