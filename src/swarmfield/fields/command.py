"""The velocity command of one robot: the sums of eq. (15) (circling a point) and (16)
(following a trajectory).

    v = S_out(−d) + N⊥ d⊥ + S_in d  [+ plane term]  + Σ_robots S_avoid d_avoid
        + Σ_obstacles S_avoid d_avoid + S_attract d_attract

The formation terms come from :func:`~swarmfield.fields.formation.formation_eq6` (eq. (16)
is the same with ``circulate = "none"``), the obstacle terms from
:func:`~swarmfield.fields.avoidance.obstacles_eq11` and the attractive point from
:func:`~swarmfield.fields.attraction.attraction_eq14`. The robot–robot sum is computed for all
robots at once by the cell list (:mod:`swarmfield.neighbors.cells`) and passed in.

The reference a robot acts on is a tuple of :data:`REFERENCE_COLUMNS`' first ten values: the
virtual centre, the formation frame's heading with its cosine and sine, the attractive point
and whether there is one (a row of the per-step table, or a robot's own estimate when the
centre is estimated); the last three columns of the table hold the centre's velocity.
"""

from __future__ import annotations

from swarmfield import _math as fm
from swarmfield._jit import inline, scalar
from swarmfield.fields.attraction import attraction_eq14
from swarmfield.fields.avoidance import obstacles_eq11
from swarmfield.fields.formation import FORM_ANY, formation_eq6

#: Columns of a reference row (one row per step, or one for a fixed reference).
REFERENCE_COLUMNS = (
    "cx", "cy", "cz", "heading", "cos", "sin", "ax", "ay", "az", "attract", "vx", "vy", "vz",
)  # fmt: skip
R_CX, R_CY, R_CZ, R_HEADING, R_COS, R_SIN, R_AX, R_AY, R_AZ, R_ATTRACT = range(10)
R_VX, R_VY, R_VZ = 10, 11, 12


@scalar
def reference_at(R, k):
    """Row k of the reference table as the tuple the command functions take."""
    return (
        R[k, 0], R[k, 1], R[k, 2], R[k, 3], R[k, 4], R[k, 5], R[k, 6], R[k, 7], R[k, 8], R[k, 9],
    )  # fmt: skip


#: Names of the terms :func:`command_terms_eq15_16` returns, in order.
TERMS = ("out", "perp", "in", "plane", "robots", "obstacles", "attract")


@scalar
def formation_terms_eq15_16(px, py, pz, ref, F, form):
    """The formation's terms of eq. (15)/(16) at p (ft, world coordinates): out, perp, in and
    plane (eq. 6), four 3-vectors. ``ref`` is the reference the robot acts on
    (:func:`reference_at`), ``F`` its formation record and ``form`` the record's code path
    (:data:`~swarmfield.fields.formation.FORM_ANY`: read from the record)."""
    cx, cy, cz, heading, ch, sh, tx, ty, tz, attract_on = ref
    ax = px - tx
    ay = py - ty
    az = pz - tz
    attract_rho = fm.sqrt(ax * ax + ay * ay + az * az) if attract_on != 0.0 else 0.0
    return formation_eq6(px - cx, py - cy, pz - cz, ch, sh, heading != 0.0, F, attract_rho, form)


@scalar
def attraction_term_eq15_16(px, py, pz, ref, T):
    """The attraction term of eq. (15)/(16) at p (ft): eq. (14) toward the reference's
    attractive point, zero without one (or with ``T`` off)."""
    if T.on and ref[R_ATTRACT] != 0.0:
        return attraction_eq14(px - ref[R_AX], py - ref[R_AY], pz - ref[R_AZ], T)
    return 0.0, 0.0, 0.0


@scalar
def own_terms_eq15_16(px, py, pz, ref, F, T):
    """The terms of eq. (15)/(16) that depend on the robot alone, at p (ft), world
    coordinates: the formation's out, perp, in and plane terms (eq. 6) and the attraction
    (eq. 14, zero without an attractive point), five 3-vectors. ``ref`` is the reference the
    robot acts on (:func:`reference_at`), ``F`` and ``T`` its formation and attraction records.
    """
    out, perp, inner, plane = formation_terms_eq15_16(px, py, pz, ref, F, FORM_ANY)
    return out, perp, inner, plane, attraction_term_eq15_16(px, py, pz, ref, T)


@scalar
def formation_part_eq15_16(out, perp, inner, plane, robots):
    """The first part of the sum of eq. (15)/(16): ((((out + perp) + in) + plane) + robots)."""
    return (
        (((out[0] + perp[0]) + inner[0]) + plane[0]) + robots[0],
        (((out[1] + perp[1]) + inner[1]) + plane[1]) + robots[1],
        (((out[2] + perp[2]) + inner[2]) + plane[2]) + robots[2],
    )


@scalar
def field_terms_eq15_16(px, py, pz, ref, F, T, robots):
    """The first part of the sum of eq. (15)/(16), ((((out + perp) + in) + plane) + robots),
    and the attraction term (two 3-vectors): everything but the obstacles, whose sum
    :func:`command_sum_eq15_16` adds between them."""
    out, perp, inner, plane, attract = own_terms_eq15_16(px, py, pz, ref, F, T)
    return formation_part_eq15_16(out, perp, inner, plane, robots), attract


@scalar
def command_sum_eq15_16(part, obstacles, attract):
    """The command of eq. (15)/(16): (part + obstacles) + attract, for the parts of
    :func:`field_terms_eq15_16` and the obstacles' sum."""
    return (
        (part[0] + obstacles[0]) + attract[0],
        (part[1] + obstacles[1]) + attract[1],
        (part[2] + obstacles[2]) + attract[2],
    )


@inline
def command_terms_eq15_16(px, py, pz, ref, F, A, T, robots, oc, orad):
    """Every term of eq. (15)/(16) for the robot at p (ft), world coordinates.

    ``ref`` is the reference the robot acts on (:func:`reference_at`), ``F``, ``A``, ``T`` the
    robot's formation, avoidance and attraction records, ``robots`` its robot–robot sum (3
    floats), ``oc`` (M, 3) and ``orad`` (M,) the obstacles (which repel only when
    ``A.enabled``). Returns the seven 3-vectors of :data:`TERMS` and the clearance (ft) to the
    nearest obstacle surface (inf without obstacles).
    """
    out, perp, inner, plane, attract = own_terms_eq15_16(px, py, pz, ref, F, T)
    ox, oy, oz, clearance = obstacles_eq11(px, py, pz, oc, orad, A)
    return out, perp, inner, plane, robots, (ox, oy, oz), attract, clearance


@inline
def command_eq15_16(px, py, pz, ref, F, A, T, robots, oc, orad):
    """The summed command of eq. (15)/(16) for one robot: (ux, uy, uz, clearance).

    The sum is formed as ((((out + perp) + in) + plane) + robots) + obstacles + attract
    (:func:`field_terms_eq15_16`, :func:`command_sum_eq15_16`), the order in which the fused
    step's lanes (:mod:`swarmfield.compiled.lanes`) form it too.
    """
    part, attract = field_terms_eq15_16(px, py, pz, ref, F, T, robots)
    ox, oy, oz, clearance = obstacles_eq11(px, py, pz, oc, orad, A)
    ux, uy, uz = command_sum_eq15_16(part, (ox, oy, oz), attract)
    return ux, uy, uz, clearance
