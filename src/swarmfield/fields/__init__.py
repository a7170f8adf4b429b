"""Pure field functions: positions (N, d) and parameters in, velocity commands (N, d) out.

One module per field family: :mod:`~swarmfield.fields.normal` (eq. 1, 2, 7, 8),
:mod:`~swarmfield.fields.limiting` (eq. 3, 4, 5, 9, 12), :mod:`~swarmfield.fields.formation`
(eq. 6), :mod:`~swarmfield.fields.avoidance` (eq. 9–11), :mod:`~swarmfield.fields.attraction`
(eq. 12–14), :mod:`~swarmfield.fields.command` (the sums (15) and (16), one robot at a time;
:func:`swarmfield.engine.command` for the whole swarm).
"""

from swarmfield.fields.attraction import AttractionParams, attraction_distance, attraction_field
from swarmfield.fields.avoidance import AvoidanceParams, obstacle_avoidance, robot_avoidance
from swarmfield.fields.formation import (
    FormationParams,
    band_axes,
    even_spacing,
    formation_field,
    formation_radius,
    formation_terms,
    plane_offset,
    ring_radius,
)
from swarmfield.fields.limiting import n_perp, s_attract, s_avoid, s_in, s_out
from swarmfield.fields.normal import (
    bivariate_gradient,
    bivariate_normal,
    direction,
    perpendicular,
    symmetric_gradient,
    symmetric_normal,
    unit,
)

__all__ = [
    "AttractionParams",
    "AvoidanceParams",
    "FormationParams",
    "attraction_distance",
    "attraction_field",
    "band_axes",
    "bivariate_gradient",
    "bivariate_normal",
    "direction",
    "even_spacing",
    "formation_field",
    "formation_radius",
    "formation_terms",
    "n_perp",
    "obstacle_avoidance",
    "perpendicular",
    "plane_offset",
    "ring_radius",
    "robot_avoidance",
    "s_attract",
    "s_avoid",
    "s_in",
    "s_out",
    "symmetric_gradient",
    "symmetric_normal",
    "unit",
]
