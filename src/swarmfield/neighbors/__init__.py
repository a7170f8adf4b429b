"""Neighbour search: the loops that visit every robot–robot pair within a cut-off.

:mod:`.cells` holds the one cell list of swarmfield (dense or hashed cells, 2D and 3D, a half
shell for antisymmetric terms, all pairs for exact sums). It is generic over the pair term: the
physics lives in :mod:`swarmfield.fields.avoidance` (:func:`~swarmfield.fields.avoidance.
avoidance_pair_eq11`), and every driver (the fused step, the array function
:func:`swarmfield.fields.robot_avoidance`) hands that one evaluator to these loops.
"""

from swarmfield.neighbors import cells

__all__ = ["cells"]
