"""The per-robot vehicle step of the fused step: one model per robot, chosen by its record.

:func:`vehicle_step` sends a robot's full row to its model's step function (``V.kind``): the
decentralised step (:mod:`swarmfield.compiled.sensed`) loops over the robots of every group
with it, so a mixed swarm is one pass. (The fused step's lanes, :mod:`swarmfield.compiled.
lanes`, pick the model once per batch of one group's robots instead.)
"""

from __future__ import annotations

from swarmfield._jit import inline
from swarmfield.vehicles.base import POINT, RC_TRUCK, UNICYCLE
from swarmfield.vehicles.point import point_step_row
from swarmfield.vehicles.rc_truck import truck_step_row
from swarmfield.vehicles.uav import uav_step_row
from swarmfield.vehicles.unicycle import unicycle_step_row


@inline
def vehicle_step(row, cx, cy, cz, V):
    """The new full row of a robot of model ``V.kind`` under the field command c."""
    kind = V.kind
    if kind == RC_TRUCK:
        return truck_step_row(row, cx, cy, cz, V)
    if kind == POINT:
        return point_step_row(row, cx, cy, cz, V)
    if kind == UNICYCLE:
        return unicycle_step_row(row, cx, cy, cz, V)
    return uav_step_row(row, cx, cy, cz, V)
