"""The peers of the fused step, each stepping the same swarm by the same method.

- :func:`python_loop_step`: a plain per-robot Python loop, the way the paper's per-robot
  S-functions compute eq. (15) (formation, all-pairs avoidance, obstacles) and the vehicle
  (point or the RC truck's exact discretised speed loop and arc), one robot at a time.
- :func:`ckdtree_step`: the numpy engine with the robot–robot sum taken over the pairs of
  ``scipy.spatial.cKDTree.query_pairs`` within the cut-off radius (numpy for everything else).
- :func:`irsim_rate`: IR-SIM stepping the same number of omnidirectional robots (its own
  kinematics and collision checks; the command is held fixed), where it is installed.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from swarmfield import engine
from swarmfield.fields.attraction import attraction_field
from swarmfield.fields.avoidance import cutoff_radius, obstacle_avoidance
from swarmfield.fields.formation import formation_terms
from swarmfield.vehicles import RCTruck
from swarmfield.vehicles.rc_truck import discrete_loop


def _sig(z: float) -> float:
    return 1.0 / (1.0 + math.exp(-z)) if z > -700.0 else 0.0


def _wrap(a: float) -> float:
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    return math.pi if w == -math.pi else w


def python_loop_step(model: engine.Model, state: engine.SwarmState) -> engine.SwarmState:
    """One step of every robot, robot by robot, in plain Python (the paper's S-functions).

    Covers the benchmark configuration: a fixed centre, α = β, circulate "ccw", unit
    avoidance over all pairs, disc obstacles; point or rc_truck vehicles.
    """
    f, a, v = model.formation, model.avoidance, model.vehicle
    ref = model.reference.at(engine.time_of(model, state))
    cx, cy = float(ref.center[0]), float(ref.center[1])
    pos = state.x[:, :2].tolist()
    n = len(pos)
    dist = model.avoidance_distance(n)
    truck = isinstance(v, RCTruck)
    if truck:
        ad, bd = (m.tolist() for m in discrete_loop(v, model.dt))
    new = state.x.copy()
    for i in range(n):
        x, y = pos[i]
        dx, dy = x - cx, y - cy
        r = math.hypot(dx, dy)
        ux, uy = (-dx / r, -dy / r) if r > 0 else (0.0, 0.0)
        s_o = 1.0 - _sig(f.alpha_out * r)
        s_i = _sig(f.alpha_in * (r - f.d_c)) - 0.5
        n_p = math.exp(-f.alpha_perp * (r - f.d_c) ** 2)
        vx = -s_o * ux + s_i * ux + n_p * uy
        vy = -s_o * uy + s_i * uy - n_p * ux
        for j in range(n):
            if j != i:
                ex, ey = x - pos[j][0], y - pos[j][1]
                rho = math.hypot(ex, ey)
                if rho > 0:
                    w = 1.0 - _sig(a.alpha * (rho - dist))
                    vx += w * ex / rho
                    vy += w * ey / rho
        obstacles = zip(model.obstacle_centers.tolist(), model.obstacle_radii.tolist(), strict=True)
        for (ox, oy), rad in obstacles:
            ex, ey = x - ox, y - oy
            rho = math.hypot(ex, ey)
            w = 1.0 - _sig(a.alpha * (rho - rad - a.obstacle_distance))
            vx += w * ex / rho
            vy += w * ey / rho
        norm = math.hypot(vx, vy)
        v_sp = min(v.kappa * norm, v.max_speed)
        psi = new[i, 2]
        if not truck:
            if norm >= 1e-12:
                px, py = v_sp * vx / norm, v_sp * vy / norm
                psi = math.atan2(py, px)
            else:
                px, py = v.kappa * vx, v.kappa * vy
            new[i, 0] = x + model.dt * px
            new[i, 1] = y + model.dt * py
            new[i, 2] = _wrap(psi)
            new[i, 3] = math.hypot(px, py)
            continue
        err = _wrap(math.atan2(vy, vx) - psi) if norm >= 1e-12 else 0.0
        alpha = min(max(err, -v.steer_limit), v.steer_limit)
        z_in = (new[i, 4], new[i, 5], new[i, 3])
        z = [sum(ad[k][c] * z_in[c] for c in range(3)) + bd[k] * v_sp for k in range(4)]
        s = z[3]
        dpsi = s * math.sin(alpha) / v.wheelbase
        half = 0.5 * dpsi
        chord = s * math.cos(alpha) * (math.sin(half) / half if half != 0.0 else 1.0)
        new[i, 0] = x + chord * math.cos(psi + half)
        new[i, 1] = y + chord * math.sin(psi + half)
        new[i, 2] = _wrap(psi + dpsi)
        new[i, 3], new[i, 4], new[i, 5], new[i, 6] = z[2], z[0], z[1], alpha
    return engine.SwarmState(state.step + 1, state.ids, state.alive, new, state.next_id)


def ckdtree_avoidance(p: np.ndarray, model: engine.Model, dist: float) -> np.ndarray:
    """Robot–robot avoidance over the cKDTree pairs within r_c (numpy for the terms): the
    "unit" shape of the benchmark configuration, S_avoid(ρ)·Δ/ρ with eq. (9)'s sigmoid."""
    from scipy.spatial import cKDTree
    from scipy.special import expit

    av = model.avoidance
    if av.shape != "unit":
        raise ValueError(f"ckdtree baseline: avoidance.shape = {av.shape!r}; it covers 'unit'")
    rc = cutoff_radius(av.alpha, av.omega, dist, av.shape, av.tol)
    pairs = cKDTree(p).query_pairs(rc, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    d = p[i] - p[j]
    rho = np.sqrt(np.maximum(np.einsum("nk,nk->n", d, d), 1e-300))
    coef = expit(-av.alpha * (rho - dist)) / rho  # S_avoid = 1 − σ(α(ρ − D)), eq. (9)
    out = np.zeros_like(p)
    for k in range(p.shape[1]):
        t = coef * d[:, k]
        out[:, k] = np.bincount(i, t, p.shape[0]) - np.bincount(j, t, p.shape[0])
    return out


def ckdtree_step(model: engine.Model, state: engine.SwarmState) -> engine.SwarmState:
    """The numpy engine's step with the neighbour sum from cKDTree (all robots alive)."""
    ref = model.reference.at(engine.time_of(model, state))
    p = state.positions
    t = formation_terms(p, ref.center, model.formation, heading=ref.heading)
    u = t["out"] + t["perp"] + t["in"]
    dist = model.avoidance_distance(p.shape[0])
    u += ckdtree_avoidance(np.ascontiguousarray(p), model, dist)
    if model.obstacle_radii.size:
        u += obstacle_avoidance(p, model.obstacle_centers, model.obstacle_radii, model.avoidance)[0]
    if model.attraction is not None and ref.attract is not None:
        u += attraction_field(p, ref.attract, model.attraction)
    x = model.vehicle.step(state.x, u, model.dt)
    return engine.SwarmState(state.step + 1, state.ids, state.alive, x, state.next_id)


IRSIM_WORLD = """\
world:
  height: {side}
  width: {side}
  step_time: 0.01
robot:
  - number: {n}
    distribution: {{name: 'random', min_distance: 0.3}}
    kinematics: {{name: 'omni'}}
    shape: {{name: 'circle', radius: 0.1}}
    vel_max: [20, 20]
"""


def irsim_rate(n: int, steps: int) -> dict:
    """IR-SIM robot-steps/s for ``n`` omnidirectional robots (headless), or why not."""
    try:
        import irsim
    except ImportError:
        return {"status": "not installed"}
    import logging
    import warnings

    logging.disable(logging.WARNING)
    warnings.filterwarnings("ignore")
    side = max(10.0, math.sqrt(n) * 3.0)
    with tempfile.TemporaryDirectory() as tmp:
        world = Path(tmp) / "world.yaml"
        world.write_text(IRSIM_WORLD.format(side=side, n=n))
        env = irsim.make(str(world), headless=True, log_level="ERROR", seed=1)
        count = len(env.robot_list)
        acts = [np.array([[1.0], [0.5]]) for _ in range(count)]
        env.step(acts, action_id=0)
        t = time.perf_counter()
        for _ in range(steps):
            env.step(acts, action_id=0)
        wall = time.perf_counter() - t
    version = getattr(irsim, "__version__", "?")
    return {
        "status": "ok",
        "version": version,
        "robots": count,
        "steps": steps,
        "wall_s": wall,
        "robot_steps_per_s": count * steps / wall,
    }
