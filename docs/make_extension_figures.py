"""Figures and numbers of docs/extensions.md (mixed swarms and 3D UAV formations).

Run from the repository root (about two minutes on 2 cores)::

    python docs/make_extension_figures.py

For each of the presets ``hetero-circle``, ``uav-shell-3d`` and ``uav-ring-3d`` it measures
the page's done-when checks over seeds 1–5 (stepping a :class:`swarmfield.Simulation`, every
10 steps = 0.1 s), prints them as the page's tables (worst over the seeds, and the spread of
each seed's worst), runs seed 1 into ``runs/extensions/NAME`` and copies its
``formation.png`` and ``metrics.png`` to ``docs/figures/ext-NAME-*.png``.
"""

from __future__ import annotations

import shutil
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.spatial.distance import cdist

from swarmfield import Simulation, simulate
from swarmfield.fields import ring_radius
from swarmfield.fields.formation import formation_radius, plane_basis, plane_offset, to_frame
from swarmfield.metrics import angular_gaps

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "figures"
RUNS = ROOT / "runs" / "extensions"
SEEDS = range(1, 6)
EVERY = 10  # steps between measurements


def _frames(name: str, seed: int):
    """(simulation, t) every ``EVERY`` steps of preset ``name`` with ``seed``."""
    sim = Simulation(name, overrides=[f"seed={seed}"])
    while sim.state.step < sim.scenario.steps:
        sim.step(EVERY)
        yield sim, sim.t


def _nearest(p: np.ndarray) -> np.ndarray:
    d = cdist(p, p)
    np.fill_diagonal(d, np.inf)
    return d.min(axis=1)


def hetero_circle(seed: int) -> dict[str, float]:
    """One ring of three vehicle kinds: gap ratio and mean radius over the last 10 s, the
    closest pair after 20 s."""
    ratios, radii, closest = [], [], []
    for sim, t in _frames("hetero-circle", seed):
        p = sim.state.positions
        if t >= 20.0 - 1e-9:
            closest.append(_nearest(p).min())
        if t >= sim.scenario.duration - 10.0 - 1e-9:
            gaps = angular_gaps(np.arctan2(p[:, 1], p[:, 0]))
            ratios.append(gaps.max() / gaps.min())
            radii.append(np.hypot(p[:, 0], p[:, 1]).mean())
    return {
        "gap_ratio": max(ratios),
        "mean_radius_ft": float(np.mean(radii)),
        "closest_after_20s_ft": min(closest),
    }


def uav_shell(seed: int) -> dict[str, float]:
    """A sphere of UAVs: each robot's distance to the shell and the spread (CV) of the
    nearest-neighbour distances over the last 10 s."""
    errors, cvs = [], []
    for sim, t in _frames("uav-shell-3d", seed):
        if t < sim.scenario.duration - 10.0 - 1e-9:
            continue
        p = sim.state.positions - sim.reference().center
        r_star = ring_radius(sim.model.formation)
        errors.append(np.abs(np.linalg.norm(p, axis=1) - r_star).max())
        nn = _nearest(p)
        cvs.append(nn.std() / nn.mean())
    return {"shell_error_ft": max(errors), "nn_cv": max(cvs)}


def uav_ring(seed: int) -> dict[str, float]:
    """A tilted ring that climbs along a path: in-plane radius error, distance from the plane
    and the gap ratio in the plane, with the centre still (15–20 s, and from 5 s after
    arrival) and moving (25 s to arrival)."""
    out: dict[str, list[float]] = {}
    for sim, t in _frames("uav-ring-3d", seed):
        ref = sim.reference()
        form = sim.model.formation
        arrive = sim.model.reference.start + sim.model.reference.length / sim.model.reference.speed
        if 15.0 <= t <= 20.0 or t >= arrive + 5.0:
            phase = "still"
        elif 25.0 <= t <= arrive:
            phase = "moving"
        else:
            continue
        local = to_frame(sim.state.positions - ref.center, ref.heading)
        e1, e2, _ = plane_basis(form.plane_normal)
        gaps = angular_gaps(np.arctan2(local @ e2, local @ e1))
        values = {
            "radius_error_ft": np.abs(formation_radius(local, form) - ring_radius(form)).max(),
            "plane_offset_ft": np.abs(plane_offset(local, form)).max(),
            "gap_ratio": gaps.max() / gaps.min(),
        }
        for key, v in values.items():
            out.setdefault(f"{phase}_{key}", []).append(float(v))
    return {k: max(v) for k, v in out.items()}


CHECKS: dict[str, Callable[[int], dict[str, float]]] = {
    "hetero-circle": hetero_circle,
    "uav-shell-3d": uav_shell,
    "uav-ring-3d": uav_ring,
}


def table(name: str, per_seed: dict[int, dict[str, float]]) -> str:
    """Markdown: each measure's worst over the seeds (max; mean for a mean radius) and the
    range of the seeds' values."""
    keys = next(iter(per_seed.values()))
    lines = [f"### {name}", "", "| measure | seeds 1–5 | range |", "|---|---|---|"]
    for key in keys:
        v = np.array([m[key] for m in per_seed.values()])
        if key.startswith("mean"):
            agg = v.mean()
        elif key.startswith("closest"):
            agg = v.min()
        else:
            agg = v.max()
        lines.append(f"| {key} | {agg:.4g} | {v.min():.4g}–{v.max():.4g} |")
    return "\n".join(lines)


def figures(name: str) -> None:
    """Run seed 1 of ``name`` (unless already there) and copy its plots into docs/figures."""
    out = RUNS / name
    if not (out / "metrics.png").is_file():
        simulate(name, out, force=True)
    for plot in ("formation", "metrics"):
        shutil.copyfile(out / f"{plot}.png", FIGURES / f"ext-{name}-{plot}.png")


def main() -> None:
    warnings.simplefilter("ignore")  # the presets' feasibility is discussed on the page
    FIGURES.mkdir(parents=True, exist_ok=True)
    for name, check in CHECKS.items():
        per_seed = {seed: check(seed) for seed in SEEDS}
        print(table(name, per_seed), end="\n\n", flush=True)
        figures(name)


if __name__ == "__main__":
    main()
