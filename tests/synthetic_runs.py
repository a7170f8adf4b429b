"""Run directories written by hand (Parquet through pyarrow), for the replay, animation and
viewer tests: 2D, 3D (``z``, ``center_z``) and mixed-vehicle (``group``) runs that the engine
does not produce yet, with lost robots, events and the per-frame band columns.

Robots circle the formation centre, which moves along +x at ``drift`` ft/s: robot i is at
angle 2πi/n + ω t on a circle of radius ``radius`` ft, heading along its motion.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import tomli_w


def robot_state(i: int, n: int, t: float, *, radius=10.0, omega=0.5, drift=0.5, dim=2):
    """(x, y, z, heading, speed) of robot ``i`` of ``n`` at time ``t`` (z is None in 2D)."""
    a = 2 * np.pi * i / n + omega * t
    x, y = drift * t + radius * np.cos(a), radius * np.sin(a)
    z = 5.0 + 2.0 * np.sin(a) if dim == 3 else None
    return x, y, z, a + np.pi / 2, radius * omega


def write_run(
    root: Path,
    *,
    n: int = 6,
    frames: int = 21,
    dt: float = 0.5,
    dim: int = 2,
    groups: list[str] | None = None,
    lost: dict[int, float] | None = None,
    events: list[dict] | None = None,
    band: bool = True,
    name: str = "synthetic",
    chunks: int = 2,
    extra_toml: str = "",
) -> Path:
    """Write a run directory under ``root`` and return it.

    ``groups`` names each robot's group (length n); ``lost`` maps robot id → time it is lost
    (from then on it keeps its position with alive False); ``events`` go to scenario.toml as
    given (``at`` plus any keys, even ones today's schema does not know)."""
    root.mkdir(parents=True, exist_ok=True)
    lost = lost or {}
    rows, refs = [], []
    for f in range(frames):
        t = round(f * dt, 9)
        for i in range(n):
            t_eff = min(t, lost.get(i, np.inf))
            x, y, z, h, v = robot_state(i, n, t_eff, dim=dim)
            row = {
                "t": t,
                "robot": i,
                "x": x,
                "y": y,
                "heading": h,
                "speed": v if t < lost.get(i, np.inf) else 0.0,
                "alive": bool(t < lost.get(i, np.inf)),
                "nearest": 2 * 10.0 * np.sin(np.pi / n),
                "clearance": np.inf,
            }
            if dim == 3:
                row["z"] = z
            if groups is not None:
                row["group"] = groups[i]
            rows.append(row)
        ref = {
            "t": t,
            "center_x": 0.5 * t,
            "center_y": 0.0,
            "heading": 0.0,
            "attract_x": 0.5 * t + 8.0,
            "attract_y": 0.0,
            "avoid_distance": 3.0,
            "alive_count": sum(t < lost.get(i, np.inf) for i in range(n)),
        }
        if dim == 3:
            ref["center_z"] = 5.0
        if band:
            ref.update(ring_radius=10.0, d_c=10.0, band_x=12.0, band_y=8.0)
        refs.append(ref)
    traj, ref = pd.DataFrame(rows), pd.DataFrame(refs)
    for sub, df in (("trajectory", traj), ("reference", ref)):
        (root / sub).mkdir(exist_ok=True)
        for c, part in enumerate(np.array_split(np.unique(df["t"]), chunks)):
            table = pa.Table.from_pandas(df[df["t"].isin(part)], preserve_index=False)
            pq.write_table(table, root / sub / f"part-{c:06d}.parquet")
    obstacles = (
        [{"center": [20.0, 3.0, 5.0], "radius": 1.5}]
        if dim == 3
        else [{"center": [20.0, 3.0], "radius": 1.5}, {"center": [-12.0, -6.0], "radius": 2.0}]
    )
    scenario = {
        "name": name,
        "future_key": 1,  # a key today's schema does not know: a replay must not care
        "duration": (frames - 1) * dt,
        "obstacles": obstacles,
        "events": events or [],
    }
    (root / "scenario.toml").write_text(tomli_w.dumps(scenario) + extra_toml)
    (root / "metrics.json").write_text(
        json.dumps({"scenario": name, "min_separation_ft": 10.0, "final_alive_count": n})
    )
    return root


def recorded(root: Path) -> pd.DataFrame:
    """The trajectory of a run directory, sorted by (t, robot)."""
    return pd.read_parquet(root / "trajectory").sort_values(["t", "robot"]).reset_index(drop=True)
