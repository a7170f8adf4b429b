"""The vehicle protocol, the state layout and the record the compiled step reads.

A vehicle model turns the field's velocity command into motion. The field generation knows
nothing about vehicles (paper, Sec. I: "the vector field generation is independent of the
specific robot vehicle architecture"); a vehicle knows nothing about fields.

State is a struct of arrays: one float64 block of shape ``(N, k)`` whose columns are named.
The first columns are always the position ``x, y`` (and ``z`` in 3D, ft), then ``heading``
(rad) and ``speed`` (ft/s); each model appends its own internal states after them
(:attr:`Vehicle.columns`). A swarm of several models keeps one block with the union of their
columns in the order of :data:`FULL_COLUMNS`; a column a robot's model does not have holds 0.

Each model is a frozen dataclass of parameters with one compiled per-robot step function over
a *full row* (the 12 values of :data:`FULL_COLUMNS`); its :meth:`Vehicle.step` (arrays in, a
new array out, no I/O) and the fused step of :mod:`swarmfield.compiled` are drivers over it.
"""

from __future__ import annotations

import math
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from swarmfield import _math as fm
from swarmfield._jit import driver, inline, record, scalar, table

FloatArray = NDArray[np.float64]

#: Columns every vehicle state block starts with (2D; 3D inserts "z" after "y").
COMMON_COLUMNS: tuple[str, ...] = ("x", "y", "heading", "speed")
#: Every state column of every model, in the order a block keeps them.
FULL_COLUMNS: tuple[str, ...] = (
    "x", "y", "z", "heading", "speed", "turn_rate", "current", "omega_m", "steer",
    "vx", "vy", "vz",
)  # fmt: skip
(F_X, F_Y, F_Z, F_HEADING, F_SPEED, F_TURN, F_CURRENT, F_OMEGA_M, F_STEER,
 F_VX, F_VY, F_VZ) = range(12)  # fmt: skip
N_FULL = len(FULL_COLUMNS)
X, Y = 0, 1  # the position columns of any block (z is 2 in 3D)

#: Model codes of the compiled step.
POINT, UNICYCLE, RC_TRUCK, UAV = 0, 1, 2, 3

VEHICLE_DTYPE = np.dtype(
    [
        ("kind", "i8"), ("dim", "i8"), ("kappa", "f8"), ("max_speed", "f8"), ("dt", "f8"),
        ("k_heading", "f8"), ("max_turn_rate", "f8"), ("literal", "i8"), ("wheelbase", "f8"),
        ("steer_limit", "f8"), ("max_accel", "f8"), ("max_climb_rate", "f8"),
        ("phi", "f8", (16,)), ("gamma", "f8", (4,)),
    ],
    align=True,
)  # fmt: skip


def blank_record(kind: int, dim: int, dt: float, kappa: float, max_speed: float) -> np.record:
    """A :data:`VEHICLE_DTYPE` record with the fields every model has."""
    r = record(VEHICLE_DTYPE)
    r.kind, r.dim, r.dt, r.kappa, r.max_speed = kind, dim, dt, kappa, max_speed
    return r


def state_columns(base: tuple[str, ...], dim: int) -> tuple[str, ...]:
    """A model's columns for ``dim``: ``base`` (its 2D columns) with "z" after "y" in 3D."""
    if dim == 3 and "z" not in base:
        return (*base[:2], "z", *base[2:])
    return base


def union_columns(models: list[Vehicle] | tuple[Vehicle, ...], dim: int) -> tuple[str, ...]:
    """The columns of one block holding robots of all ``models``, in :data:`FULL_COLUMNS` order."""
    have = {c for m in models for c in m.state_columns(dim)}
    return tuple(c for c in FULL_COLUMNS if c in have)


def column_map(columns: tuple[str, ...]) -> NDArray[np.int64]:
    """For each of :data:`FULL_COLUMNS`, its index in ``columns`` (−1 when absent)."""
    return np.array(
        [columns.index(c) if c in columns else -1 for c in FULL_COLUMNS], dtype=np.int64
    )


@runtime_checkable
class Vehicle(Protocol):
    """What the engine needs from a vehicle model."""

    #: Short model name used in scenario files (``swarm.vehicle``).
    name: str

    @property
    def columns(self) -> tuple[str, ...]:
        """Names of the 2D state columns; starts with :data:`COMMON_COLUMNS`."""
        ...

    def state_columns(self, dim: int) -> tuple[str, ...]:
        """Names of the state columns in ``dim`` dimensions."""
        ...

    @property
    def max_dt(self) -> float:
        """Largest step (s) the model integrates accurately and stably."""
        ...

    def initial_state(self, positions: FloatArray, headings: FloatArray) -> FloatArray:
        """State (N, k) at rest at ``positions`` (N, 2|3) ft, ``headings`` (N,) rad."""
        ...

    def record(self, dt: float, dim: int) -> np.record:
        """The :data:`VEHICLE_DTYPE` record of this model for steps of ``dt`` s."""
        ...

    def step(self, state: FloatArray, command: FloatArray, dt: float) -> FloatArray:
        """Advance ``state`` (N, k) by ``dt`` s under the field command ``command`` (N, d).

        ``command`` is the raw field sum (v_x, v_y[, v_z]) of eq. (6)/(15)/(16), before the κ
        scale of eq. (24); the model applies κ and its own limits.
        """
        ...


# -- full rows ----------------------------------------------------------------------------------


@inline
def _at(x, t, j):
    return x[t, j] if j >= 0 else 0.0


@inline
def load_row(x, t, cmap):
    """Row t of the block ``x`` as a full row (12 floats; 0 for columns it lacks)."""
    return (
        _at(x, t, cmap[0]), _at(x, t, cmap[1]), _at(x, t, cmap[2]), _at(x, t, cmap[3]),
        _at(x, t, cmap[4]), _at(x, t, cmap[5]), _at(x, t, cmap[6]), _at(x, t, cmap[7]),
        _at(x, t, cmap[8]), _at(x, t, cmap[9]), _at(x, t, cmap[10]), _at(x, t, cmap[11]),
    )  # fmt: skip


@inline
def store_row(out, u, cmap, row):
    """Write the full row ``row`` into row u of ``out`` (only the columns it has); returns
    True when every stored value is finite."""
    finite = True
    for c in range(12):
        j = cmap[c]
        if j >= 0:
            out[u, j] = row[c]
            finite &= math.isfinite(row[c])
    return finite


@scalar
def step_rows(step_fn, x, command, V, cmap, out):
    """``out[i] = step_fn(x[i], command[i], V)`` for every row (the array driver of a model)."""
    three = command.shape[1] == 3
    for i in range(x.shape[0]):
        row = load_row(x, i, cmap)
        cz = command[i, 2] if three else 0.0
        store_row(out, i, cmap, step_fn(row, command[i, 0], command[i, 1], cz, V))


def check_state(state: FloatArray, command: FloatArray, n_columns: int, dt: float) -> None:
    """Validate the shapes of ``state`` (N, k) and ``command`` (N, d) and the step ``dt`` > 0."""
    if state.ndim != 2 or state.shape[1] != n_columns:
        raise ValueError(f"state: expected shape (N, {n_columns}), got {state.shape}")
    if command.ndim != 2 or command.shape[0] != state.shape[0] or command.shape[1] not in (2, 3):
        raise ValueError(
            f"command: expected shape ({state.shape[0]}, 2) or ({state.shape[0]}, 3), "
            f"got {command.shape}"
        )
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: must be a finite number > 0; got {dt!r}")


PI = math.pi
TWO_PI = 2.0 * math.pi


#: TWO_PI = TWO_PI_HI + TWO_PI_LO exactly, TWO_PI_HI of 33 significant bits: k·TWO_PI_HI is
#: exact for |k| < 2^20 turns.
TWO_PI_HI = 6.2831853069365025
TWO_PI_LO = 2.430837753308879e-10


@scalar
def wrap(a):
    """The angle ``a`` (rad) wrapped to (−π, π]: mod(a + π, 2π) − π, as numpy's mod.

    For a + π in (−2π, 4π) the remainder is formed without fmod, bit for bit as numpy forms
    it (fmod is exact there: t, t − 2π by Sterbenz's lemma, or t + 2π rounded as numpy adds
    2π to a negative remainder); elsewhere by turns k = ⌊t/2π⌋ taken off with 2π in two parts
    (exact to rounding for |a| < 2^20·2π; a NaN or infinite angle gives NaN). Without
    branches: every form is computed and one selected, so loops over robots vectorise.
    """
    t = a + PI
    k = np.floor(t * (1.0 / TWO_PI))
    far = (t - k * TWO_PI_HI) - k * TWO_PI_LO
    far = fm.select(far < 0.0, far + TWO_PI, far)
    far = fm.select(far >= TWO_PI, far - TWO_PI, far)
    m = fm.select(
        (0.0 <= t) & (t < TWO_PI),
        t,
        fm.select(
            (TWO_PI <= t) & (t < 2.0 * TWO_PI),
            t - TWO_PI,
            fm.select((-TWO_PI < t) & (t < 0.0), t + TWO_PI, far),
        ),
    )
    w = m - PI
    return fm.select(w == -PI, PI, w)


@driver
def _wrap_rows(a, out):
    for i in range(a.size):
        out[i] = wrap(a[i])


def wrap_angle(a: FloatArray | float) -> FloatArray:
    """Wrap angles (rad) to the half-open interval (−π, π] (:func:`wrap`, any shape)."""
    arr = np.asarray(a, dtype=np.float64)
    flat = np.ascontiguousarray(arr).reshape(-1)
    out = np.empty(flat.size)
    _wrap_rows(flat, out)
    return out.reshape(arr.shape) if arr.ndim else out[0]


def array_step(
    rows, params, state: FloatArray, command: FloatArray, dt: float, dim: int | None = None
) -> FloatArray:
    """A model's :meth:`Vehicle.step`: check the arrays, then its compiled array driver ``rows``
    (over :func:`step_rows`) on the model's record and state columns for ``dim`` (the
    command's dimension when None; ground vehicles pass 2)."""
    s = np.ascontiguousarray(state, dtype=np.float64)
    c = np.ascontiguousarray(command, dtype=np.float64)
    if dim is None:
        dim = c.shape[1] if c.ndim == 2 else 2
    cols = params.state_columns(dim)
    check_state(s, c, len(cols), dt)
    out = np.empty_like(s)
    rows(s, c, table(VEHICLE_DTYPE, [params.record(float(dt), dim)]), column_map(cols), out)
    return out


def rest_state(positions: FloatArray, headings: FloatArray, columns: tuple[str, ...]) -> FloatArray:
    """State block (N, len(columns)) of robots at rest: position, wrapped heading, zeros else.

    ``positions`` (N, 2) or (N, 3) ft must match the block's position columns.
    """
    p = np.asarray(positions, dtype=np.float64)
    h = np.asarray(headings, dtype=np.float64)
    dim = 3 if "z" in columns else 2
    if p.ndim != 2 or p.shape[1] != dim:
        raise ValueError(f"positions: expected shape (N, {dim}), got {p.shape}")
    if h.shape != (p.shape[0],):
        raise ValueError(f"headings: expected shape ({p.shape[0]},), got {h.shape}")
    out = np.zeros((p.shape[0], len(columns)), dtype=np.float64)
    out[:, :dim] = p
    out[:, columns.index("heading")] = wrap_angle(h)
    return out
