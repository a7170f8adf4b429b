"""Metrics: pure functions over a recording (arrays or DataFrames in, numbers out).

:func:`frame_metrics` measures one recorded instant; :func:`time_series` applies it to every
frame of a trajectory (:func:`group_series`: to each group's robots alone); :func:`summarize`
reduces a series and a trajectory to the numbers of ``metrics.json``. Every key carries its
unit in its name (``_ft``, ``_deg``, ``_s``, ``_ft_s``); ratios and fractions have none. What
each metric means, and its tolerance, is listed in docs/reproduction.md ("Metrics").

Everything is computed from the trajectory and reference datasets (and the scenario's
parameters): positions in the formation frame are ``to_frame(p − centre, heading)`` with the
reference's centre and heading, so *along* is the path direction and *across* its left normal.
Each robot is measured against **its group's** formation in force at that instant (a
:class:`FormationSchedule` per group: the scenario's formation, then each ``set`` event's),
never the starting one: its radius ρ is the in-plane radius for a ring (2D, or a 3D ring in
the plane with normal ``plane_normal``) and the ellipsoidal radius for a shell, its bearing
is taken in its ring's plane, and a 3D ring adds its signed distance from that plane.
``nearest`` and ``clearance`` may be null (NaN in pandas): no neighbour within the avoidance
cut-off, no obstacle; the minima skip them. A decentralised run (``[sensing]``) adds how well
the robots know the centre and the leader's handovers (:mod:`.decentralised`).

The modules, in import order (each imports only those before it): :mod:`.band` (each robot
against its group's formation), :mod:`.frame` (one instant), :mod:`.window` (reductions of a
span of frames), :mod:`.decentralised`, :mod:`.series` (a whole recording), :mod:`.phases`
(still and moving reference), :mod:`.summary` (``metrics.json``). Every name is importable
from ``swarmfield.metrics``.
"""

from __future__ import annotations

from swarmfield.metrics.band import (
    BandGeometry,
    Formations,
    FormationSchedule,
    as_schedule,
    as_schedules,
    band_axes,
    band_columns,
    band_geometry,
    band_scale,
    band_semi_axes,
    band_tolerance,
    group_index,
    is_shell,
)
from swarmfield.metrics.decentralised import (
    ESTIMATE_COLUMNS,
    ESTIMATE_TOL_FT,
    HANDOVER_RATIO,
    PRE_LOSS_WINDOW_S,
    estimate_columns,
    estimate_errors,
    estimate_summary,
    leader_handovers,
)
from swarmfield.metrics.frame import (
    COVERAGE_TOL,
    SPEED_LIMIT_TOL,
    STEER_LIMIT_TOL,
    VehicleLimits,
    angular_gaps,
    axis_to_track_deg,
    band_coverage_gap,
    band_fraction,
    converge_time,
    frame_metrics,
    gap_uniformity,
    nn_distances,
    obstacle_clearance,
    principal_axes,
    steer_estimate,
    time_at,
    track_errors,
)
from swarmfield.metrics.phases import (
    MOVING_SPEED,
    phase_summary,
    reference_phases,
)
from swarmfield.metrics.series import (
    group_series,
    per_robot_window,
    time_series,
    turn_saturation,
)
from swarmfield.metrics.summary import (
    convergence,
    summarize,
)

__all__ = [
    "BandGeometry",
    "COVERAGE_TOL",
    "ESTIMATE_COLUMNS",
    "ESTIMATE_TOL_FT",
    "FormationSchedule",
    "Formations",
    "HANDOVER_RATIO",
    "MOVING_SPEED",
    "PRE_LOSS_WINDOW_S",
    "SPEED_LIMIT_TOL",
    "STEER_LIMIT_TOL",
    "VehicleLimits",
    "angular_gaps",
    "as_schedule",
    "as_schedules",
    "axis_to_track_deg",
    "band_axes",
    "band_columns",
    "band_coverage_gap",
    "band_fraction",
    "band_geometry",
    "band_scale",
    "band_semi_axes",
    "band_tolerance",
    "converge_time",
    "convergence",
    "estimate_columns",
    "estimate_errors",
    "estimate_summary",
    "frame_metrics",
    "gap_uniformity",
    "group_index",
    "group_series",
    "is_shell",
    "leader_handovers",
    "nn_distances",
    "obstacle_clearance",
    "per_robot_window",
    "phase_summary",
    "principal_axes",
    "reference_phases",
    "steer_estimate",
    "summarize",
    "time_at",
    "time_series",
    "track_errors",
    "turn_saturation",
]
