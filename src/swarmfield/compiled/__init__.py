"""The compiled hot path: n fused steps of the whole swarm in one numba call.

:func:`advance` computes, for every robot and every step, the command of eq. (15)/(16)
(formation, robot–robot avoidance through the cell list, obstacles, attractive point) and the
vehicle step, with each robot reading the records of its group, looping over the steps in
compiled code. :func:`terms` gives every term of the command at given positions without
stepping (for :meth:`Simulation.evaluate`, the field plots and the diagnostics of a failed
step). Both drive the same per-robot functions of :mod:`swarmfield.fields` and
:mod:`swarmfield.vehicles` that the public array functions drive.

Properties: memory O(N) (no N × N array; float64 state); deterministic, bitwise the same for
any thread count; lost robots (``alive`` False) frozen and excluded; a step that makes a live
robot's state non-finite stops the loop there (see :func:`advance`).
"""

from __future__ import annotations

import math
import threading
import weakref
from typing import Any, NamedTuple

import numpy as np

from swarmfield._jit import threads
from swarmfield.compiled import loop, parts, plan, sensed, threaded
from swarmfield.fields.avoidance import POSITION_ERROR
from swarmfield.fields.command import R_ATTRACT, REFERENCE_COLUMNS, TERMS
from swarmfield.reference import FixedReference

#: Live robots from which a step runs on ``numba.get_num_threads()`` threads.
PARALLEL_MIN = 8192
#: Live robots from which a call starts from the order the last call ended in (see
#: :meth:`_Static.order_for`).
ORDER_HINT_MIN = 1024
#: Live robots from which the step keeps a neighbour list over several steps (a Verlet list,
#: :mod:`swarmfield.neighbors.verlet`) instead of sorting the robots into cells each step.
LIST_MIN = 4096
#: ``engine.neighbour_skin = "auto"``: the skin (ft) is at least this fraction of the cut-off,
AUTO_SKIN = 0.2
#: and at least the distance (ft) the fastest vehicle covers in this many steps at its top
#: speed (so that the list lasts about 4 steps: 0.49·s ≈ 3.9 steps), and at most the cut-off.
AUTO_STEPS = 8
#: A skin below this fraction of the cut-off is no skin (no list): the 2 % of s/2 that the
#: rebuild criterion keeps in hand must stay far above the rounding of the positions.
MIN_SKIN = 1e-6

__all__ = [
    "AUTO_SKIN",
    "AUTO_STEPS",
    "LIST_MIN",
    "MIN_SKIN",
    "PARALLEL_MIN",
    "advance",
    "kernel_args",
    "skin_for",
    "terms",
]


class _Static:
    """What a model fixes for every call: its tables for the last distances seen."""

    def __init__(self, model: Any) -> None:
        self.model = weakref.ref(model)
        self.key: tuple | None = None
        self.tables: plan.Tables | None = None
        self.fixed = type(model.reference) is FixedReference
        self.ref: np.ndarray | None = None
        self.has_attract = False  # (fixed reference) whether it has an attractive point
        self.order: np.ndarray | None = None  # the live rows as the last call ended
        self.listed: _Listed | None = None  # the neighbour list as the last call left it
        self.lock = threading.Lock()
        #: the threaded list build's record of its last build (grid, pairs per layer), which
        #: sizes the next one's parts (threaded._listing; a hint: any record, same result)
        self.list_record: list = [None, None]

    def list_for(self, state: Any, act: np.ndarray, group: np.ndarray, rl: float) -> tuple:
        """The last arguments of :func:`loop.kernel_listed` for a call from ``state`` with the
        live rows ``act`` (in the order the call gathers them) and list radius rl (ft): (ref0,
        ws, start, partner, ref, kept, nx, ny, nz). ``kept``: they hold the list the last call
        of this model left, which is the list a build from the state's ``neighbour_ref``
        would give — the state's ``neighbour_ref`` is the one that call returned, with the
        same values, the live rows are in the order it ended in, each in the same group, the
        list radius is the same. Else fresh arrays (then the call builds the list). The list
        is handed to one call at a time (two threads stepping one model each get their own)."""
        with self.lock:
            lst, self.listed = self.listed, None
        if (
            lst is not None
            and state.neighbour_ref is lst.ref_out
            and act is lst.order
            and lst.rl == rl
            and np.array_equal(group[act], lst.ws.stab)
            and np.array_equal(state.neighbour_ref.view(np.int64), lst.ref_in.view(np.int64))
        ):
            return (lst.ref_in, lst.ws, lst.start, lst.partner, lst.ref, True, lst.nx, lst.ny,
                    lst.nz)  # fmt: skip
        m = act.size
        start, partner, ref = parts.new_list(m)
        return (_list_ref(state), parts.new_workspace(m), start, partner, ref, False, 1, 1, 1)

    def keep_list(self, ws: Any, start: Any, ref: Any, order: Any, out: tuple, rl: float) -> Any:
        """Keep the neighbour list a call ended with (``order``: the live rows as it ended;
        ``out``: the kernel's last items), and return the ``neighbour_ref`` for the state: a
        read-only copy of the kernel's array, the very object :meth:`list_for` looks for (the
        kernel's own array stays here: a read-only array handed to a kernel would be a type of
        its own, compiled again)."""
        ref_in, partner, listed, nx, ny, nz = out
        ref_out = ref_in.copy()
        ref_out.setflags(write=False)
        if listed:
            with self.lock:
                self.listed = _Listed(ref_out, ref_in, order, ws, start, partner, ref, rl, nx,
                                      ny, nz)  # fmt: skip
        return ref_out

    def order_for(self, act: np.ndarray, alive: np.ndarray) -> np.ndarray:
        """The live rows ``act`` in the order the last call of this model ended in, where it
        holds the same rows (else ``act``). The step sorts the robots into the cell list's
        order, which depends on the positions and rows alone: starting from the order it
        ended in, the first sort of a call finds them almost in place instead of in row
        order (scattered over the swarm), which at 10⁶ robots cost more than a step."""
        order = self.order
        if (
            order is not None
            and order.size == act.size
            and order.max(initial=-1) < alive.size
            and alive[order].all()
        ):
            return order  # as many rows, each alive, none twice: the same rows
        return act

    def sensing_for(self, model: Any, sp: Any) -> np.ndarray:
        """The sensing table of ``model`` (built once)."""
        if getattr(self, "sensing", None) is None:
            self.sensing = plan.sensing_record(model, sp)
        return self.sensing

    def tables_for(self, model: Any, distances: np.ndarray, has_attract: bool) -> plan.Tables:
        key = (tuple(np.asarray(distances).tolist()), bool(has_attract))
        if self.tables is None or key != self.key:
            self.tables = plan.tables(model, distances, has_attract)
            self.key = key
        return self.tables


class _Listed(NamedTuple):
    """A neighbour list as a call left it (:meth:`_Static.list_for`)."""

    ref_out: np.ndarray  # the neighbour_ref the call returned
    ref_in: np.ndarray  # its values, for the next call's kernel (writeable, never handed out)
    order: np.ndarray  # the live rows as the call ended
    ws: Any  # its workspace (canonical order of the list's build)
    start: np.ndarray
    partner: np.ndarray
    ref: np.ndarray  # the build positions, canonical slots
    rl: float  # the list's radius (ft)
    nx: int
    ny: int
    nz: int


class _Memo:
    """The :class:`_Static` of the last model seen (keyed on identity: models are frozen)."""

    entry: _Static | None = None


def _static(model: Any) -> _Static:
    e = _Memo.entry
    if e is None or e.model() is not model:
        e = _Memo.entry = _Static(model)
    return e


def kernel_args(model: Any, state: Any, n: int) -> tuple[tuple, np.ndarray]:
    """The arguments of :func:`loop.kernel_serial` for ``n`` steps of ``model`` from
    ``state``, and the avoidance distances D (ft) per group they use."""
    st = _static(model)
    x = np.ascontiguousarray(state.x, dtype=np.float64)
    alive = np.ascontiguousarray(state.alive, dtype=np.bool_)
    group = np.ascontiguousarray(state.group, dtype=np.int64)
    act = alive.nonzero()[0]
    distances = model.avoidance_distances(alive, group)
    if st.fixed:
        if st.ref is None:
            st.ref = plan.reference_rows(model, 0, 1)
            st.has_attract = bool(st.ref[:, R_ATTRACT].any())
        ref = st.ref
        has_attract = st.has_attract
    else:
        ref = plan.reference_rows(model, int(state.step), int(n))
        has_attract = bool(ref[:, R_ATTRACT].any())
    tb = st.tables_for(model, distances, has_attract)
    return (x, alive, act, group, int(n), ref, tb), distances


def skin_for(model: Any, tb: plan.Tables, live: int) -> float:
    """The skin (ft) of the neighbour list for ``live`` robots of ``model`` under the tables
    ``tb``; 0: no list (fewer than :data:`LIST_MIN` robots, no avoidance, an infinite cut-off,
    or ``engine.neighbour_skin`` below :data:`MIN_SKIN` × the cut-off, 0 included). ``"auto"``
    (None): the larger of :data:`AUTO_SKIN` × the cut-off and :data:`AUTO_STEPS` steps of the
    fastest vehicle at its top speed (fast robots outrun a thin skin: the list would be built
    nearly every step), at most the cut-off (a skin beyond it lists more pairs than the cells
    screen); docs/performance.md has the measurements behind it."""
    if live < LIST_MIN or not tb.avoid_on or not math.isfinite(tb.rc):
        return 0.0
    skin = getattr(model, "neighbour_skin", None)
    if skin is None:
        step = float(np.max(tb.veh["max_speed"] * tb.veh["dt"]))  # ft a robot moves in a step
        skin = min(max(AUTO_SKIN * tb.rc, AUTO_STEPS * step), tb.rc)
    return float(skin) if skin >= MIN_SKIN * tb.rc else 0.0


def _list_ref(state: Any) -> np.ndarray:
    """The state's neighbour-list build positions (N, 4), NaN where it has none; writeable
    (the kernels are compiled for writeable arrays only)."""
    ref = getattr(state, "neighbour_ref", None)
    n = state.x.shape[0]
    if ref is None or np.shape(ref) != (n, 4):
        return np.full((n, 4), np.nan)
    ref = np.ascontiguousarray(ref, dtype=np.float64)
    return ref if ref.flags.writeable else ref.copy()


def advance(model: Any, state: Any, n: int) -> tuple:
    """``n`` ≥ 1 fused steps of ``model`` from ``state``; see :func:`swarmfield.engine.advance`.

    Returns (x, done, nearest, clearance, distances, sensed, neighbour_ref): the state block
    after ``done`` steps (fewer than n when a step made a live robot's state non-finite: the
    loop stops right after it), each robot's nearest-neighbour distance and obstacle
    clearance (ft) of the command of the last step taken, each group's avoidance distance D
    (ft), with sensing the new (estimates, position history, estimate history), else None,
    and with the neighbour list (:func:`skin_for`) each row's position at its last build and
    its radius (N, 4), else None. Raises ValueError when a live position is not finite.

    With the list, a robot's terms are added in the order of the list's last build: the
    state carries its positions (``neighbour_ref``), and a call whose state holds them for
    every live robot rebuilds the list from them, so a run split into calls, or resumed from
    a checkpoint, is bitwise the same as one call. The sums differ from the cell list's
    every step only in the order of their additions.
    """
    if int(n) < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    cols = model.columns
    if state.x.ndim != 2 or state.x.shape[1] != len(cols):
        raise ValueError(
            f"state: expected {len(cols)} columns ({', '.join(cols)}), got shape {state.x.shape}"
        )
    args, distances = kernel_args(model, state, n)
    if model.sensing is not None:
        return _advance_sensed(model, state, args, distances)
    st = _static(model)
    act = args[2]
    hinted = act.size >= ORDER_HINT_MIN
    if hinted:
        args = (*args[:2], st.order_for(act, args[1]), *args[3:])
    workers = threads() if act.size >= PARALLEL_MIN else 1
    tb = args[6]
    skin = skin_for(model, tb, act.size)
    listing = None
    if skin > 0:
        rl = tb.rc + skin
        ref0, *lst = st.list_for(state, args[2], args[3], rl)
        listing = (ref0, skin, *lst)
    if workers > 1:  # (without the list, the two-argument call the threaded driver always had)
        out = (
            threaded.run(args, workers)
            if listing is None
            else threaded.run(args, workers, listing, st.list_record)
        )
    elif listing is not None:
        out = loop.kernel_listed(*args, *listing)
    else:
        out = loop.kernel_serial(*args)
    x, nearest, clearance, done, status, order = out[:6]
    if hinted:
        st.order = order
    if status == loop.STATUS_BAD_POSITION:
        raise ValueError(POSITION_ERROR)
    _lost_clearance(args, clearance)
    nref = None
    if listing is not None:
        nref = st.keep_list(listing[2], listing[3], listing[5], order, out[6:], rl)
    return x, int(done), nearest, clearance, distances, None, nref


def _lost_clearance(args: tuple, clearance: np.ndarray) -> None:
    """The obstacle clearance of the lost robots (they keep their rows; the kernels leave it
    inf) into ``clearance``, where there are lost robots and obstacles."""
    x0, alive, act, _, _, _, tb = args
    if act.size < alive.size and tb.orad.size:
        loop.lost_clearance(x0, alive, tb, clearance)


def _advance_sensed(model: Any, state: Any, args: tuple, distances: np.ndarray) -> tuple:
    """:func:`advance` with sensing: the kernel of :mod:`.sensed` (one thread)."""
    from swarmfield import sensing as sn_mod

    x0, alive, act, group, n, ref, tb = args
    sp = model.sensing
    if type(model.reference) is not FixedReference:
        ref = plan.reference_rows(model, int(state.step), int(n) + 1)
    sn = _static(model).sensing_for(model, sp)
    leader = sn_mod.leader_row(sp, state.ids, alive) if sp.estimated else -1
    E0, H0, EH0 = state.est, state.history, state.est_history
    if E0 is None or H0 is None or EH0 is None:
        raise ValueError("state: a model with sensing needs est, history and est_history")
    out = sensed.kernel_sensed(
        x0, alive, act, group, n, ref, tb, sn, E0, H0, EH0, int(state.step), leader,
        float(model.dt),
    )  # fmt: skip
    x, E, H, EH, nearest, clearance, done, status = out
    if status == sensed.STATUS_BAD_POSITION:
        raise ValueError(POSITION_ERROR)
    _lost_clearance(args, clearance)
    return x, int(done), nearest, clearance, distances, (E, H, EH), None


def terms(model: Any, positions: Any, alive: Any, ref: Any, group: Any = None) -> tuple:
    """Every term of eq. (15)/(16) at ``positions`` (N, d) for the reference ``ref``.

    Returns (terms, nearest, clearance, distances): a dict of (N, d) arrays keyed by
    :data:`~swarmfield.fields.command.TERMS` (live robots exert and feel the robot–robot
    term; the others feel all the rest), the diagnostics (ft) and each group's D (ft).
    """
    p = np.ascontiguousarray(positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != model.dim:
        raise ValueError(f"positions: expected shape (N, {model.dim}), got {p.shape}")
    n = p.shape[0]
    a = np.ascontiguousarray(alive, dtype=np.bool_)
    g = np.zeros(n, np.int64) if group is None else np.ascontiguousarray(group, dtype=np.int64)
    distances = model.avoidance_distances(a, g)
    R = np.zeros((1, len(REFERENCE_COLUMNS)))
    has_attract = plan.reference_row(ref, R[0])
    tb = plan.tables(model, distances, has_attract)
    out = np.zeros((7, n, 3))
    near = np.full(n, math.inf)
    clear = np.full(n, math.inf)
    if not loop.evaluate(p, a, g, R, tb, out, near, clear):
        raise ValueError(POSITION_ERROR)
    res = {name: out[j, :, : model.dim].copy() for j, name in enumerate(TERMS)}
    return res, near, clear, distances
