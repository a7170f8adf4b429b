"""The velocity command of one robot: the sums of eq. (15) (circling a point) and (16)
(following a trajectory).

    v = S_out(−d) + N⊥ d⊥ + S_in d  [+ plane term]  + Σ_robots S_avoid d_avoid
        + Σ_obstacles S_avoid d_avoid + S_attract d_attract

The formation terms come from :func:`~swarmfield.fields.formation.formation_eq6` (eq. (16)
is the same with ``circulate = "none"``), the obstacle terms from
:func:`~swarmfield.fields.avoidance.obstacles_eq11` and the attractive point from
:func:`~swarmfield.fields.attraction.attraction_eq14`. The robot–robot sum is computed for all
robots at once by the cell list (:mod:`swarmfield.neighbors.cells`) and passed in.

The reference of one step is a row of :data:`REFERENCE_COLUMNS`: the virtual centre, the
formation frame's heading with its cosine and sine, the attractive point and whether there is
one.
"""

from __future__ import annotations

import math

from swarmfield._jit import inline
from swarmfield.fields.attraction import attraction_eq14
from swarmfield.fields.avoidance import obstacles_eq11
from swarmfield.fields.formation import formation_eq6

#: Columns of a reference row (one row per step, or one for a fixed reference).
REFERENCE_COLUMNS = ("cx", "cy", "cz", "heading", "cos", "sin", "ax", "ay", "az", "attract")
R_CX, R_CY, R_CZ, R_HEADING, R_COS, R_SIN, R_AX, R_AY, R_AZ, R_ATTRACT = range(10)
#: Names of the terms :func:`command_terms_eq15_16` returns, in order.
TERMS = ("out", "perp", "in", "plane", "robots", "obstacles", "attract")


@inline
def command_terms_eq15_16(px, py, pz, R, k, F, A, T, robots, oc, orad):
    """Every term of eq. (15)/(16) for the robot at p (ft), world coordinates.

    ``R[k]`` is this step's reference row, ``F``, ``A``, ``T`` the robot's formation,
    avoidance and attraction records, ``robots`` its robot–robot sum (3 floats), ``oc`` (M, 3)
    and ``orad`` (M,) the obstacles (which repel only when ``A.enabled``).
    Returns the seven 3-vectors of :data:`TERMS` and the clearance (ft) to the nearest
    obstacle surface (inf without obstacles).
    """
    qx = px - R[k, R_CX]
    qy = py - R[k, R_CY]
    qz = pz - R[k, R_CZ]
    heading = R[k, R_HEADING]
    has_attract = R[k, R_ATTRACT] != 0.0
    ax = px - R[k, R_AX]
    ay = py - R[k, R_AY]
    az = pz - R[k, R_AZ]
    attract_rho = math.sqrt(ax * ax + ay * ay + az * az) if has_attract else 0.0
    out, perp, inner, plane = formation_eq6(
        qx, qy, qz, R[k, R_COS], R[k, R_SIN], heading != 0.0, F, attract_rho
    )
    ox, oy, oz, clearance = obstacles_eq11(px, py, pz, oc, orad, A)
    if T.on and has_attract:
        attract = attraction_eq14(ax, ay, az, T)
    else:
        attract = (0.0, 0.0, 0.0)
    return out, perp, inner, plane, robots, (ox, oy, oz), attract, clearance


@inline
def command_eq15_16(px, py, pz, R, k, F, A, T, robots, oc, orad):
    """The summed command of eq. (15)/(16) for one robot: (ux, uy, uz, clearance).

    The sum is formed as ((((out + perp) + in) + plane) + robots) + obstacles + attract.
    """
    out, perp, inner, plane, rob, obs, att, clearance = command_terms_eq15_16(
        px, py, pz, R, k, F, A, T, robots, oc, orad
    )
    ux = ((((out[0] + perp[0]) + inner[0]) + plane[0]) + rob[0]) + obs[0] + att[0]
    uy = ((((out[1] + perp[1]) + inner[1]) + plane[1]) + rob[1]) + obs[1] + att[1]
    uz = ((((out[2] + perp[2]) + inner[2]) + plane[2]) + rob[2]) + obs[2] + att[2]
    return ux, uy, uz, clearance
