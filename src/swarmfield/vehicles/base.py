"""The vehicle protocol.

A vehicle model turns the field's velocity command into motion. The field generation knows
nothing about vehicles (paper, Sec. I: "the vector field generation is independent of the
specific robot vehicle architecture"); a vehicle knows nothing about fields.

State is a struct of arrays: one float64 block of shape ``(N, k)`` per vehicle model, whose
columns are named by :attr:`Vehicle.columns`. The first columns are always ``x, y`` (ft),
``heading`` (rad) and ``speed`` (ft/s); a model appends its own internal states after them.

A model is a frozen dataclass of parameters; :meth:`Vehicle.step` is pure (arrays in, a new
array out, no I/O, no mutation of its inputs) and advances every robot by one fixed step.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Columns every vehicle state block starts with.
COMMON_COLUMNS: tuple[str, ...] = ("x", "y", "heading", "speed")
X, Y, HEADING, SPEED = 0, 1, 2, 3


@runtime_checkable
class Vehicle(Protocol):
    """What the engine needs from a vehicle model."""

    #: Short model name used in scenario files (``swarm.vehicle``).
    name: str

    @property
    def columns(self) -> tuple[str, ...]:
        """Names of the state columns; starts with :data:`COMMON_COLUMNS`."""
        ...

    @property
    def max_dt(self) -> float:
        """Largest step (s) the model integrates accurately and stably."""
        ...

    def initial_state(self, positions: FloatArray, headings: FloatArray) -> FloatArray:
        """State (N, k) of robots at rest at ``positions`` (N, 2) ft, ``headings`` (N,) rad."""
        ...

    def step(self, state: FloatArray, command: FloatArray, dt: float) -> FloatArray:
        """Advance ``state`` (N, k) by ``dt`` s under the field command ``command`` (N, 2).

        ``command`` is the raw field sum (v_x, v_y) of eq. (6)/(15)/(16), before the κ scale of
        eq. (24); the model applies κ and its own limits.
        """
        ...


def wrap_angle(a: FloatArray | float) -> FloatArray:
    """Wrap angles (rad) to the half-open interval (−π, π]."""
    w = np.mod(np.asarray(a, dtype=np.float64) + np.pi, 2.0 * np.pi) - np.pi
    # mod maps +π to −π; the interval we promise is (−π, π].
    return np.where(w == -np.pi, np.pi, w)
