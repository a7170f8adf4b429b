"""The compiled hot path: n fused steps of the whole swarm in one numba call.

:func:`advance` computes, for every robot and every step, the command of eq. (15)/(16)
(formation, robot–robot avoidance through a cell list with the cut-off of
:func:`swarmfield.neighbors.cutoff_radius`, obstacles, attractive point) and the vehicle step
(point, unicycle, RC truck with the exact discretised speed loop), looping over the steps in
compiled code. It is a second implementation of :func:`swarmfield.engine.step`, which stays the
reference: tests/test_compiled.py compares the two. Choice of tool: numba, because the rest of
the project already compiles its neighbour kernel with it, its on-disk cache (``cache=True``)
makes later runs start in well under a second, and the kernels stay plain Python that reads
like the numpy reference.

Properties: memory O(N) (no N × N array; float64 state); deterministic, bitwise the same
for any thread count; lost robots (``alive`` False) frozen and excluded; a step that makes a
live robot's state non-finite stops the loop there (see :func:`advance`).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import replace
from typing import Any

import numba
import numpy as np

from swarmfield.compiled import loop, plan, threaded
from swarmfield.compiled.plan import unsupported
from swarmfield.neighbors.kernel import POSITION_ERROR
from swarmfield.reference import FixedReference

#: Live robots from which a step runs on ``numba.get_num_threads()`` threads.
PARALLEL_MIN = 8192

BACKENDS = ("auto", "numpy", "numba")

__all__ = ["BACKENDS", "PARALLEL_MIN", "advance", "kernel_args", "unsupported", "use_fused"]


def use_fused(model: Any) -> bool:
    """Whether :func:`swarmfield.engine.step` runs the fused step for ``model``.

    ``model.backend``: "numpy" never, "auto" when :func:`unsupported` finds nothing, "numba"
    always (ValueError naming what is not supported when it cannot).
    """
    backend = model.backend
    if backend == "numpy":
        return False
    if backend not in BACKENDS:
        raise ValueError(f"engine.backend = {backend!r}; allowed: {', '.join(BACKENDS)}")
    reason = _static(model).reason
    if backend == "numba" and reason is not None:
        raise ValueError(
            f"engine.backend = 'numba': the compiled step does not support {reason}; "
            "use backend = 'auto' (falls back to numpy there) or 'numpy'"
        )
    return reason is None


class _Static:
    """What a model fixes for every call: the support verdict and the parameter arrays."""

    def __init__(self, model: Any) -> None:
        self.model = weakref.ref(model)
        self.reason = unsupported(model)
        self.ready = False
        self.distance = math.nan
        self.avoid = np.zeros(0)

    def arrays(self, model: Any) -> None:
        if self.ready:
            return
        self.formation = plan.formation_vector(model)
        self.vehicle = plan.vehicle_vector(model)
        self.oc = np.ascontiguousarray(model.obstacle_centers, dtype=np.float64).reshape(-1, 2)
        self.orad = np.ascontiguousarray(model.obstacle_radii, dtype=np.float64).reshape(-1)
        self.fixed = type(model.reference) is FixedReference
        if self.fixed:
            self.ref, self.attract = plan.reference_arrays(model, 0, 1)
        self.ready = True

    def avoidance(self, model: Any, distance: float) -> np.ndarray:
        if not (distance == self.distance or (math.isnan(distance) and self.avoid.size)):
            self.avoid = plan.avoidance_vector(model, distance)
            self.distance = distance
        return self.avoid


class _Memo:
    """The :class:`_Static` of the last model seen (a cache, keyed on identity: models are
    frozen, so one built once serves every call with that model)."""

    entry: _Static | None = None


def _static(model: Any) -> _Static:
    e = _Memo.entry
    if e is None or e.model() is not model:
        e = _Memo.entry = _Static(model)
    return e


def kernel_args(model: Any, state: Any, n: int) -> tuple[tuple, float]:
    """The arguments of the :mod:`.loop` kernels for ``n`` steps of ``model`` from ``state``, and
    the avoidance distance D (ft) they use."""
    st = _static(model)
    st.arrays(model)
    x = np.ascontiguousarray(state.x, dtype=np.float64)
    alive = np.ascontiguousarray(state.alive, dtype=np.bool_)
    act = np.flatnonzero(alive)
    distance = plan.avoidance_distance(model, act.size)
    if st.fixed:
        ref, attract = st.ref, st.attract
    else:
        ref, attract = plan.reference_arrays(model, int(state.step), n)
    args = (
        x,
        alive,
        act.astype(np.int64, copy=False),
        int(n),
        ref,
        st.formation,
        st.avoidance(model, distance),
        attract,
        st.vehicle,
        st.oc,
        st.orad,
    )
    return args, distance


def advance(model: Any, state: Any, n: int) -> tuple[Any, Any]:
    """Advance ``state`` by ``n`` ≥ 1 fused steps; see :func:`swarmfield.engine.advance`.

    Returns the new state and the :class:`~swarmfield.engine.Diagnostics` of the command of
    the last step taken (at the state before it). If a step makes a live robot's state
    non-finite, the loop stops after that step: the state returned is that non-finite state
    (``state.step`` tells which step), as :func:`swarmfield.engine.step` would have returned
    it. Raises ValueError when the model is not supported or a live position is not finite.
    """
    from swarmfield.engine import Diagnostics

    reason = _static(model).reason
    if reason is not None:
        raise ValueError(f"the compiled step does not support {reason}")
    if int(n) < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if state.x.ndim != 2 or state.x.shape[1] != len(model.vehicle.columns):
        raise ValueError(
            f"state: expected {len(model.vehicle.columns)} columns for vehicle "
            f"{model.vehicle.name!r}, got shape {state.x.shape}"
        )
    args, distance = kernel_args(model, state, n)
    workers = numba.get_num_threads()
    if workers > 1 and args[2].size >= PARALLEL_MIN:
        x, nearest, clearance, done, status = threaded.run(args, workers)
    else:
        x, nearest, clearance, done, status = loop.kernel_serial(*args)
    if status == loop.STATUS_BAD_POSITION:
        raise ValueError(POSITION_ERROR)
    new = replace(state, step=int(state.step) + int(done), x=x)
    return new, Diagnostics(nearest, clearance, distance)
