"""One benchmark case, run in a fresh process: ``python benchmarks/cases.py '<json spec>'``.

Prints one JSON line: the spec's measurements plus the process's peak resident memory
(``VmHWM``) and its resident memory after the imports (the interpreter and libraries alone).
:mod:`run` starts one process per case so that each peak belongs to that case only.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402

from swarmfield import engine  # noqa: E402
from swarmfield.fields.avoidance import cutoff_radius  # noqa: E402
from swarmfield.simulation import Simulation  # noqa: E402

#: Neighbours inside the cut-off radius the scaling cases are spawned for.
NEIGHBOURS = 20.0


def vm(field: str) -> float:
    """A ``/proc/self/status`` memory field in MiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024.0
    return math.nan


def cutoff(alpha=8.0, omega=0.005, distance=6.0, shape="unit", tol=1e-9) -> float:
    """The default cut-off radius r_c (ft)."""
    return cutoff_radius(alpha, omega, distance, shape, tol)


#: The mixed swarm's three groups: vehicle and share of the robots.
MIXED = (
    ("trucks", "rc_truck", 1 / 3),
    ("unicycles", "unicycle", 1 / 3),
    ("points", "point", 1 / 3),
)


def swarm_scenario(n: int, vehicle: str, *, radius: float | None = None, duration=1.0) -> dict:
    """N robots at the density that puts ~NEIGHBOURS inside r_c, with the paper's gains and
    avoidance (every robot avoids every other).

    ``vehicle`` is a vehicle name (one group in a uniform disc, circling a ring of radius
    0.8·R), ``"mixed"`` (the three groups of :data:`MIXED` in one disc, one ring) or ``"uav"``
    (``dim = 3``: UAVs in a uniform ball spreading over a spherical shell of radius 0.8·R).
    """
    rc = cutoff()
    three = vehicle == "uav"
    if radius is not None:
        r = radius
    elif three:
        r = rc * (n / NEIGHBOURS) ** (1 / 3)  # ball: n (rc / r)^3 robots within rc
    else:
        r = rc * math.sqrt(n / NEIGHBOURS)
    spawn = {"kind": "uniform_ball" if three else "uniform_disc", "radius": r}
    sc: dict = {
        "name": f"bench-{vehicle}-{n}",
        "duration": duration,
        "dt": 0.01,
        "seed": 1,
        "formation": {"d_c": max(10.0, 0.8 * r)},
    }
    if vehicle == "mixed":
        counts = [int(n * share) for _, _, share in MIXED]
        counts[0] += n - sum(counts)
        sc["swarm"] = {
            "groups": [
                {"name": name, "count": c, "vehicle": v, "spawn": spawn}
                for (name, v, _), c in zip(MIXED, counts, strict=True)
            ]
        }
    else:
        sc["swarm"] = {"count": n, "vehicle": vehicle, "spawn": spawn}
    if three:
        sc["dim"] = 3
        sc["formation"]["shape"] = "shell"
    return sc


def _timed(fn, repeats: int) -> tuple[float, float]:
    """Least wall and process-CPU time (s) of ``repeats`` calls."""
    wall, cpu = math.inf, math.inf
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall = min(wall, time.perf_counter() - t)
        cpu = min(cpu, time.process_time() - c)
    return wall, cpu


def case_scaling(spec: dict) -> dict:
    """Robot-steps/s of one implementation for N robots (fused, numpy, ckdtree, python)."""
    n, vehicle, impl, steps = spec["n"], spec["vehicle"], spec["impl"], spec["steps"]
    sim = Simulation(swarm_scenario(n, vehicle))
    backend = {"fused": "numba", "numpy": "numpy"}.get(impl, "numpy")
    model = replace(sim.model, backend=backend)
    if "skin" in spec:  # engine.neighbour_skin (ft, or "auto"); 0: the cell list every step
        model = replace(model, neighbour_skin=None if spec["skin"] == "auto" else spec["skin"])
    s0 = sim.state
    if impl in ("fused", "numpy"):
        engine.advance(model, s0, 1)  # warm-up: loads the compiled code

        def go():
            engine.advance(model, s0, steps)

    else:
        from baselines import ckdtree_step, python_loop_step

        one = python_loop_step if impl == "python" else ckdtree_step
        one(model, s0)

        def go():
            s = s0
            for _ in range(steps):
                s = one(model, s)

    wall, cpu = _timed(go, spec.get("repeats", 1))
    return {
        "wall_s": wall,
        "cpu_s": cpu,
        "robot_steps_per_s": n * steps / wall,
        "ns_per_robot_step": wall / (n * steps) * 1e9,
        "cpu_ns_per_robot_step": cpu / (n * steps) * 1e9,
    }


def case_irsim(spec: dict) -> dict:
    from baselines import irsim_rate

    return irsim_rate(spec["n"], spec["steps"])


def case_paper_circle(spec: dict) -> dict:
    """paper-circle (10 trucks, 60 s, dt 10 ms) in process, after warm-up."""
    sim = Simulation("paper-circle")
    s0, total = sim.state, sim.scenario.steps
    stride = sim.scenario.record_stride
    out: dict = {"steps": total, "record_stride": stride}
    fused = replace(sim.model, backend="numba")
    engine.advance(fused, s0, stride)  # warm-up

    def chunks():
        s = s0
        while s.step < total:
            s, _ = engine.advance(fused, s, min(stride, total - s.step))

    def stepwise():
        s = s0
        for _ in range(total):
            s, _ = engine.step(fused, s)

    for name, fn in (("fused_chunks", chunks), ("fused_steps", stepwise)):
        wall, _ = _timed(fn, 3)
        out[name] = {"wall_s": wall, "realtime_factor": total * sim.model.dt / wall}
    wall, _ = _timed(lambda: engine.advance(fused, s0, total), 3)
    out["fused_one_call"] = {"wall_s": wall, "realtime_factor": total * sim.model.dt / wall}
    reference = replace(sim.model, backend="numpy")
    n_np = spec.get("numpy_steps", total)
    engine.step(reference, s0)
    wall, _ = _timed(lambda: engine.advance(reference, s0, n_np), 1)
    out["numpy"] = {
        "steps_timed": n_np,
        "wall_s": wall * total / n_np,
        "realtime_factor": n_np * sim.model.dt / wall,
    }
    from swarmfield.run import run

    def whole_run():
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            run("paper-circle", Path(tmp) / "run", plots=False)

    whole_run()
    wall, _ = _timed(whole_run, 2)
    out["run_no_plots"] = {"wall_s": wall, "realtime_factor": total * sim.model.dt / wall}
    return out


def case_figure_presets(spec: dict) -> dict:
    """The presets of Figs. 5–7 (``gradient = "scaled"``, a moving reference, obstacles in
    Fig. 7), in process after warm-up: the fused step against the numpy composition of the
    same equations (``backend = "numpy"``, the engine these presets fell back to)."""
    out: dict = {}
    steps, numpy_steps = spec.get("steps", 2000), spec.get("numpy_steps", 200)
    for name in ("paper-trajectory", "paper-trajectory-nolimit", "paper-obstacles"):
        sim = Simulation(name)
        s0 = sim.state
        fused = replace(sim.model, backend="numba")
        reference = replace(sim.model, backend="numpy")
        engine.advance(fused, s0, 10)
        engine.advance(reference, s0, 2)
        wall, _ = _timed(lambda m=fused, s=s0: engine.advance(m, s, steps), 3)
        np_wall, _ = _timed(lambda m=reference, s=s0: engine.advance(m, s, numpy_steps), 1)
        out[name] = {
            "robots": int(s0.n),
            "fused_steps_per_s": steps / wall,
            "fused_realtime_factor": steps * sim.model.dt / wall,
            "numpy_steps_per_s": numpy_steps / np_wall,
            "speedup": (steps / wall) / (numpy_steps / np_wall),
        }
    return out


def case_step_parts(spec: dict) -> dict:
    """Where one step of N rc_trucks goes, on one thread, with the robots in the cell list's
    canonical order (as inside the fused loop): the cell build, the pair sweep (eq. 9–11 for
    each pair within r_c), the per-robot pass (eq. 15/16 and the vehicle, eq. 17–27); the
    pairs per robot; and the bytes of the arrays one step reads and writes per robot."""
    with _one_thread():
        return _step_parts(spec)


@contextlib.contextmanager
def _one_thread():
    """numba on one thread inside the block (its setting restored after)."""
    import numba

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(threads)


def _in_cell_order(model, state) -> tuple:
    """The fused step's arguments for one step from ``state`` and its live robots gathered and
    sorted into the cell list's canonical order, as inside the fused loop: (args, X, ids,
    grp, ws), ws a workspace built over them."""
    from swarmfield import compiled
    from swarmfield.compiled import parts

    args, _ = compiled.kernel_args(model, state, 1)
    x0, _, act, group, _, _, tb = args
    X, ids, grp = parts.gather(x0, act, group)
    ws = parts.new_workspace(X.shape[0])
    parts.build(X, ids, grp, tb, ws)
    o = ws.order.copy()
    X, ids, grp = np.ascontiguousarray(X[o]), ids[o].copy(), grp[o].copy()
    return args, X, ids, grp, ws


def _step_parts(spec: dict) -> dict:
    from scipy.spatial import cKDTree

    from swarmfield.compiled import loop, parts

    n = spec["n"]
    sim = Simulation(swarm_scenario(n, "rc_truck"))
    s1, _ = engine.advance(sim.model, sim.state, 3)
    args, X, ids, grp, ws = _in_cell_order(sim.model, s1)
    ref, tb = args[5], args[6]
    XN, near, clear = np.empty_like(X), np.empty(n), np.empty(n)

    def build():
        return parts.build(X, ids, grp, tb, ws)

    def build_sweep():
        loop.neighbours(X, ids, grp, tb, ws)

    def rows():
        parts.rows(0, n, X, ws, ref, 0, tb, XN, near, clear)

    reps = spec.get("repeats", 5)
    t_build = _timed(build, reps)[0]
    t_sweep = _timed(build_sweep, reps)[0] - t_build
    t_rows = _timed(rows, reps)[0]
    steps = spec.get("steps", 10)
    t_step = _timed(lambda: loop.kernel_serial(*args[:4], steps, *args[5:]), 2)[0] / steps
    pairs = len(cKDTree(X[:, :2]).query_pairs(tb.rc, output_type="ndarray"))
    moved = X.nbytes + XN.nbytes + sum(a.nbytes for a in ws) + near.nbytes + clear.nbytes
    ns = 1e9 / n
    return {
        "n": n,
        "build_ns": t_build * ns,
        "sweep_ns": t_sweep * ns,
        "rows_ns": t_rows * ns,
        "serial_step_ns": t_step * ns,
        "pairs_within_rc_per_robot": pairs / n,
        "sweep_ns_per_pair": t_sweep * 1e9 / max(pairs, 1),
        "bytes_per_robot_step": moved / n,
    }


def case_transcendentals(spec: dict) -> dict:
    """ns per value of the elementary functions: the C library's as numba compiles them (one
    value at a time: independent calls, what a robot loop sees, and a dependent chain, the
    latency), :mod:`swarmfield._math`'s in a loop LLVM vectorises (what the step uses), and
    numpy's vectorised ufuncs for comparison."""
    import numba

    from swarmfield import _math as fm

    n = spec.get("n", 1_000_000)
    x = np.random.default_rng(1).uniform(-5.0, 5.0, n)
    out = np.empty_like(x)

    def over(value):
        """A compiled loop o[i] = value(x[i]), ``value`` inlined into it (so it can vectorise)."""

        @numba.njit(cache=False)
        def loop(x, o):
            for i in range(x.size):
                o[i] = value(x[i])

        return loop

    inlined = numba.njit(forceinline=True)
    values = {
        "numba": {  # the C library's, as numba compiles math.*
            "exp": inlined(lambda v: math.exp(v)),
            "sin": inlined(lambda v: math.sin(v)),
            "atan2": inlined(lambda v: math.atan2(v, 1.3)),
            "sqrt": inlined(lambda v: math.sqrt(abs(v))),
        },
        "vectorised": {  # swarmfield._math's
            "exp": inlined(lambda v: fm.exp(v)),
            "sin": inlined(lambda v: fm.sin(v)),
            "atan2": inlined(lambda v: fm.atan2(v, 1.3)),
            "sqrt": inlined(lambda v: fm.sqrt(abs(v))),
        },
    }

    @numba.njit(cache=False)
    def chain_exp(x):
        s = 0.0
        for i in range(x.size):
            s = math.exp(-abs(x[i] + 1e-3 * s))
        return s

    res: dict = {}
    for kind, fns in values.items():
        for name, value in fns.items():
            loop = over(value)
            loop(x, out)
            res[f"{kind}_{name}_ns"] = _timed(lambda f=loop: f(x, out), 5)[0] / n * 1e9
    chain_exp(x)
    res["numba_exp_dependent_ns"] = _timed(lambda: chain_exp(x), 5)[0] / n * 1e9
    ax = np.abs(x)
    for name, fn, arg in (("exp", np.exp, x), ("sin", np.sin, x), ("sqrt", np.sqrt, ax)):
        res[f"numpy_{name}_ns"] = _timed(lambda f=fn, a=arg: f(a, out=out), 5)[0] / n * 1e9
    res["numpy_arctan2_ns"] = _timed(lambda: np.arctan2(x, 1.3, out=out), 5)[0] / n * 1e9
    return res


def case_pair_term(spec: dict) -> dict:
    """ns per pair of the avoidance pair term of eq. (9)–(11) (the default "unit" shape) over
    a buffer of pairs, as the sweep computes it (:func:`swarmfield.neighbors.sweep._lane_loop`,
    8 lanes, the offsets read from the buffer's rows): in the loop compiled for the
    main code path alone (what the sweep runs for this record) and in the loop for any form,
    which reads the path from the record (what it ran before: LLVM computes every path and
    selects one; what the "gradient" shape and the printed form run)."""
    import numba

    from swarmfield._jit import table
    from swarmfield._scratch import floats, wide_vectors
    from swarmfield.fields import avoidance as av
    from swarmfield.neighbors import sweep

    pairs = sweep.PAIRS
    if 4 * pairs != 2048:
        raise ValueError("case pair_term: its stack arrays are of 4·PAIRS = 2048 floats")
    reps = spec.get("reps", 20_000)
    P = table(av.AVOIDANCE_DTYPE, [av.avoidance_record(av.AvoidanceParams())])[0]
    rng = np.random.default_rng(1)
    sp = rng.uniform(0.0, 60.0, (4000, 3))
    sp[:, 2] = 0.0
    pa_ = np.sort(rng.integers(0, 3900, pairs))
    ps_ = pa_ + rng.integers(1, 100, pairs)
    pr2 = ((sp[pa_] - sp[ps_]) ** 2).sum(axis=1)
    pd = np.ascontiguousarray((sp[pa_] - sp[ps_]).T).reshape(3 * pairs)  # rows x, y, z

    def loop(form: int):
        @numba.njit(cache=False, error_model="numpy")
        def run(P, pd, pr2, out, reps):
            wide_vectors()
            for _ in range(reps):
                t = floats(2048)  # sweep.PAIRS4 (a literal: a stack array)
                sweep._lane_loop(av.avoidance_lane_eq11, P, form, pairs, pd, pr2, t)
                out[0] += t[0] + t[pairs - 1]

        return run

    out = np.zeros(1)
    res: dict = {"pairs": pairs}
    for name, form in (("main_form", sweep.MAIN_FORM), ("any_form", sweep.ANY_FORM)):
        run = loop(form)
        run(P, pd, pr2, out, 1)
        wall = _timed(lambda f=run: f(P, pd, pr2, out, reps), spec.get("repeats", 5))[0]
        res[f"{name}_ns_per_pair"] = wall / reps / pairs * 1e9
    return res


def case_vectorisation(spec: dict) -> dict:
    """What of the step's hot loops LLVM vectorised, read from their optimised LLVM IR: per
    function, the instructions on vectors of doubles (``<k x double>``, and the widest k), the
    transcendental functions called one value at a time (the C library's or LLVM's scalar
    intrinsics), and the scalar square roots. A function's IR holds what LLVM inlined into it
    (for the stages below, the whole per-robot or per-pair physics). And which vehicle models'
    step functions were compiled for the truck swarm (the truck's alone: numba prunes the
    others). Run in an empty numba cache (``"cache": "cold"``): a function loaded from the
    cache has no IR to read."""
    import re

    from swarmfield import compiled
    from swarmfield.compiled import lanes
    from swarmfield.neighbors import cells, sweep, verlet

    sim = Simulation(swarm_scenario(spec.get("n", 1000), "rc_truck"))
    model = replace(sim.model, backend="numba")
    engine.advance(model, sim.state, 1)
    least, compiled.LIST_MIN = compiled.LIST_MIN, 1  # and the neighbour list's stages (the
    engine.advance(model, sim.state, 1)  # swarm is below LIST_MIN)
    compiled.LIST_MIN = least
    out: dict = {}
    hot = {
        "lanes.batch (per-robot pass: eq. 15/16, the truck)": lanes.batch,
        "sweep.flush (pair terms of eq. 11, then their sums)": sweep.flush,
        "sweep.dense_layer (pair screening)": sweep.dense_layer,
        "verlet.list_layer (listed pair screening)": verlet.list_layer,
        "cells.build (cell list)": cells.build,
    }
    for name, fn in hot.items():
        if not fn.signatures:
            out[name] = "not compiled in this process (loaded from the cache?)"
            continue
        ir = fn.inspect_llvm(fn.signatures[0])
        widths = [int(k) for k in re.findall(r"<(\d+) x double>", ir)]
        out[name] = {
            "vector_double_instructions": len(widths),
            "widest_vector": max(widths, default=1),
            # the C library's, or LLVM's intrinsics (a vector one, llvm.exp.v4f64, is still
            # one library call per lane)
            "scalar_calls": {
                f: len(re.findall(rf"call [^\n]*@(?:llvm\.)?{f}(?:\.f64|\.v\d+f64)?\(", ir))
                for f in ("exp", "sin", "cos", "atan2", "fmod")
            },
            "scalar_sqrt": len(re.findall(r"@llvm\.sqrt\.f64\(", ir)),
        }
    # numba prunes the other vehicle models' branches of the per-robot pass (their ndim test
    # on tb.models): a truck swarm's step compiles the truck's step function alone
    from swarmfield.vehicles import point, rc_truck, uav, unicycle

    models = (point.point_step_row, rc_truck.truck_step_row, uav.uav_step_row,
              unicycle.unicycle_step_row)  # fmt: skip
    out["vehicle_models_compiled"] = [f.__name__ for f in models if f.signatures]
    return out


def case_big_scenario(spec: dict) -> dict:
    """10⁵ rc_trucks, 1 s at dt 10 ms, a disc at ~1 robot per 10 ft²: fused vs cKDTree."""
    from baselines import ckdtree_step

    n = spec["n"]
    radius = math.sqrt(n * 10.0 / math.pi)
    sim = Simulation(swarm_scenario(n, "rc_truck", radius=radius))
    fused = replace(sim.model, backend="numba")
    s0, total = sim.state, sim.scenario.steps
    engine.advance(fused, s0, 1)
    wall, cpu = _timed(lambda: engine.advance(fused, s0, total), 1)
    kd_steps = spec.get("ckdtree_steps", 3)
    ckdtree_step(sim.model, s0)

    def kd():
        s = s0
        for _ in range(kd_steps):
            s = ckdtree_step(sim.model, s)

    kd_wall, _ = _timed(kd, 1)
    return {
        "n": n,
        "radius_ft": radius,
        "steps": total,
        "fused_wall_s": wall,
        "fused_cpu_s": cpu,
        "fused_robot_steps_per_s": n * total / wall,
        "ckdtree_steps_timed": kd_steps,
        "ckdtree_wall_s": kd_wall * total / kd_steps,
        "ckdtree_robot_steps_per_s": n * kd_steps / kd_wall,
        "speedup": kd_wall * total / kd_steps / wall,
    }


def case_neighbour_list(spec: dict) -> dict:
    """What the neighbour list (a Verlet list: skin s kept over several steps,
    :mod:`swarmfield.neighbors.verlet`) saves the serial step of N rc_trucks: the cell build
    and sweep as the step runs them without the list, against a step with the list (the
    positions into its slots and its sweep), its rebuild (the cell build at r_c + s and the
    listing), and how often the rebuild comes (every K steps: K = (s/2) / the largest
    distance a robot moved in a step, measured over the first ``steps`` steps from the
    scenario's start)."""
    with _one_thread():
        return _neighbour_list(spec)


def _neighbour_list(spec: dict) -> dict:
    from swarmfield.compiled import loop, parts

    n, steps = spec.get("n", 100_000), spec.get("steps", 20)
    sim = Simulation(swarm_scenario(n, "rc_truck"))
    model = replace(sim.model, neighbour_skin=0.0)
    s0 = sim.state
    s1, _ = engine.advance(model, s0, steps)
    moved = np.hypot(*(s1.positions - s0.positions).T).max() / steps  # ft per step, at most
    args, X, ids, grp, ws = _in_cell_order(model, s1)
    tb = args[6]
    reps = spec.get("repeats", 5)
    t_build = _timed(lambda: parts.build(X, ids, grp, tb, ws), reps)[0]
    t_cells = _timed(lambda: loop.neighbours(X, ids, grp, tb, ws), reps)[0]
    loop.neighbours(X, ids, grp, tb, ws)
    want = np.empty_like(ws.acc)
    want[ws.sid] = ws.acc  # the cell sweep's sums, by row
    ns = 1e9 / n
    out: dict = {
        "n": n,
        "cut_off_ft": tb.rc,
        "largest_move_per_step_ft": moved,
        "cell_build_ns": t_build * ns,
        "cell_build_and_sweep_ns": t_cells * ns,
        "skins": {},
    }
    for skin in spec.get("skins", [0.5, 1.0, 1.5, 2.0]):
        out["skins"][str(skin)] = _with_list(skin, X, ids, grp, tb, ws, want, t_cells, moved, reps)
    return out


def _with_list(skin, X, ids, grp, tb, ws, want, t_cells, moved, reps) -> dict:
    """:func:`case_neighbour_list` for one skin s (ft), through the fused step's own parts."""
    from swarmfield.compiled import loop, parts

    n = X.shape[0]
    ns = 1e9 / n
    rl = tb.rc + skin
    start, partner, ref = parts.new_list(n)
    got: dict = {}

    def rebuild():
        got["built"] = parts.list_rebuild(X, ids, grp, tb, rl, ws, start, partner, ref)

    t_rebuild = _timed(rebuild, reps)[0]
    _, dense, nx, ny, nz, _, lst, listed = got["built"]
    if not listed:
        raise ValueError("the neighbour list needs the dense cell layout")
    layers = nz if tb.dim == 3 else ny

    def step():  # as the threaded driver's parts, on one thread
        parts.list_load(0, n, X, tb, ws, ref)
        for phase in (0, 1):
            parts.list_part(phase, 0, (layers - phase + 1) // 2, nx, ny, tb, ws, start, lst)

    step()
    sums = np.empty_like(want)
    sums[ws.sid] = ws.acc  # by row, to compare with the cell sweep's sums
    t_step = _timed(step, reps)[0]
    t_threads = _timed(_rebuild_on_threads(X, ids, grp, tb, rl, ws, start, lst, ref), reps)[0]
    every = max(1.0, loop.verlet.HALF_SKIN * skin / moved) if moved > 0 else math.inf
    return {
        "listed_pairs_per_robot": float((start[:, 1] - start[:, 0]).sum()) / n,
        "list_sweep_ns": t_step * ns,
        "rebuild_ns": t_rebuild * ns,
        "rebuild_on_two_threads_ns": t_threads * ns,
        "rebuild_every_steps": every,
        "list_ns_per_step": (t_step + t_rebuild / every) * ns,
        "saved_ns_per_step": (t_cells - t_step - t_rebuild / every) * ns,
        "largest_difference_from_the_cell_sweep": float(np.abs(sums - want)[:, :3].max()),
    }


def _rebuild_on_threads(X, ids, grp, tb, rl, ws, start, partner, ref) -> Callable[[], None]:
    """The threaded driver's rebuild of the list as a call: the cell list, then the listing in
    4 parts on the calling thread and one pool thread (``threaded._listing``), the partner
    array and the pairs of each layer kept from one rebuild to the next, as the driver keeps
    them within a call."""
    from concurrent.futures import ThreadPoolExecutor

    from swarmfield.compiled import parts, threaded

    pool = ThreadPoolExecutor(max_workers=1)
    kept, last = [partner], [None, None]

    def rebuild() -> None:
        _, _, nx, ny, nz, _, _ = parts.list_cells(X, ids, grp, tb, rl, ws)
        kept[0] = threaded._listing(pool, 1, 4, nx, ny, nz, tb, rl, ws, start, kept[0], ref, last)

    return rebuild


def case_calls_memory(spec: dict) -> dict:
    """Resident memory (VmRSS) and its peak (VmHWM), MiB, after each of ``calls`` calls of
    ``engine.advance`` of ``steps`` steps: every call from the same state (as the scaling case
    times it), or each from the last one's (``"chain": true``, as a run goes on). Shows what
    the C library's allocator keeps from call to call (docs/performance.md, "Memory at 10⁶");
    run it with and without ``MALLOC_MMAP_THRESHOLD_`` set to compare."""
    sim = Simulation(swarm_scenario(spec["n"], spec.get("vehicle", "rc_truck")))
    model = replace(sim.model, backend="numba")
    s, rss, hwm = sim.state, [], []
    for _ in range(spec.get("calls", 6)):
        out, _ = engine.advance(model, s, spec.get("steps", 2))
        if spec.get("chain", False):
            s = out
        del out
        rss.append(vm("VmRSS"))
        hwm.append(vm("VmHWM"))
    return {"rss_mib": rss, "hwm_mib": hwm, "malloc_mmap_threshold": os.environ.get(
        "MALLOC_MMAP_THRESHOLD_", "(default)")}  # fmt: skip


def case_skins(spec: dict) -> dict:
    """ns per robot-step of N rc_trucks on a ring (``avoidance.distance = "auto"``: crowded)
    for each ``engine.neighbour_skin`` of ``skins`` (ft, "auto", 0 = no list), on one thread,
    in calls of 10 steps after ``warm_steps`` steps (the swarm settled on its ring)."""
    from swarmfield import compiled

    with _one_thread():
        n = spec.get("n", 5000)
        sc = swarm_scenario(n, "rc_truck", duration=20.0)
        sc["avoidance"] = {**sc.get("avoidance", {}), "distance": "auto"}
        sim = Simulation(sc)
        s0, _ = engine.advance(sim.model, sim.state, spec.get("warm_steps", 200))
        args, _ = compiled.kernel_args(sim.model, s0, 1)
        out: dict = {"n": n, "cut_off_ft": args[6].rc, "ns_per_robot_step": {}}
        for skin in spec.get("skins", [0, "auto", 0.5, 1.0, 1.6]):
            model = replace(sim.model, neighbour_skin=skin)

            def calls(model=model):
                s = s0
                for _ in range(10):
                    s, _ = engine.advance(model, s, 10)

            out["ns_per_robot_step"][str(skin)] = (
                _timed(calls, spec.get("repeats", 3))[0] / (n * 100) * 1e9
            )
        return out


def case_first_call(spec: dict) -> dict:
    """First step of paper-circle, then the threaded driver's first call (the caller points
    NUMBA_CACHE_DIR at an empty directory for a cold cache; ``startup_s`` holds the imports)."""
    t0 = time.perf_counter()
    sim = Simulation("paper-circle")
    model = replace(sim.model, backend="numba")
    t1 = time.perf_counter()
    engine.step(model, sim.state)
    t2 = time.perf_counter()
    from swarmfield import compiled
    from swarmfield.compiled import threaded

    args, _ = compiled.kernel_args(model, sim.state, 1)
    threaded.run(args, 2)
    t3 = time.perf_counter()
    return {
        "model_s": t1 - t0,
        "serial_first_step_s": t2 - t1,
        "threaded_first_step_s": t3 - t2,
        "numba_cache_dir": os.environ.get("NUMBA_CACHE_DIR", "(default: __pycache__)"),
    }


CASES = {
    "scaling": case_scaling,
    "irsim": case_irsim,
    "paper_circle": case_paper_circle,
    "big_scenario": case_big_scenario,
    "figure_presets": case_figure_presets,
    "step_parts": case_step_parts,
    "transcendentals": case_transcendentals,
    "pair_term": case_pair_term,
    "vectorisation": case_vectorisation,
    "first_call": case_first_call,
    "neighbour_list": case_neighbour_list,
    "skins": case_skins,
    "calls_memory": case_calls_memory,
}


def main() -> None:
    t_start = time.perf_counter()
    # BENCH_T0: time.time() when run.py started this process: spawn + interpreter + imports
    t_import = time.time() - float(os.environ.get("BENCH_T0", time.time()))
    spec = json.loads(sys.argv[1])
    base = vm("VmRSS")
    result = CASES[spec["case"]](spec)
    result.update(
        {
            "peak_rss_mib": vm("VmHWM"),
            "rss_after_imports_mib": base,
            "numba_threads": __import__("numba").get_num_threads(),
            "case_wall_s": time.perf_counter() - t_start,
            "startup_s": t_import,
        }
    )
    print(json.dumps({"spec": spec, "result": result}, default=float))


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
