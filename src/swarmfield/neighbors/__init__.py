"""Neighbour search: the loops that visit every robot–robot pair within a cut-off.

:mod:`.cells` builds the one cell list of swarmfield (dense or hashed cells, 2D and 3D, one
cell for exact sums); :mod:`.sweep` visits its pairs (a half shell for antisymmetric terms,
each robot's own neighbours otherwise); :mod:`.verlet` keeps, for a large swarm, each robot's
half-shell partners within the cut-off plus a skin over several steps (a Verlet list) and
sweeps those. The sweeps are generic over the pair term: the physics lives in
:mod:`swarmfield.fields.avoidance` (:func:`~swarmfield.fields.avoidance.avoidance_pair_eq11`),
and every driver (the fused step, the array function :func:`swarmfield.fields.robot_avoidance`)
hands that one evaluator to these loops.
"""

from swarmfield.neighbors import cells, sweep, verlet

__all__ = ["cells", "sweep", "verlet"]
