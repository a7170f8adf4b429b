"""The data a viewer page embeds: a run's frames, decimated to a size a browser handles.

Decimation (the limits a page keeps to, whatever the run):

- at most :data:`MAX_FRAMES` frames, evenly spread over the run (every recorded frame when
  the run has fewer and the robot-frame budget allows);
- at most :data:`MAX_SAMPLES` robot-frames in all (robots × frames, ≈ 14 bytes each in the
  page): a larger swarm gets fewer frames, down to :data:`MIN_FRAMES`, and beyond that an
  evenly spread subset of the robots (by id).

So a 10-robot run of 60 s recorded every 0.1 s keeps all 601 frames (≈ 0.1 MB of data), a
10⁴-robot run keeps 60 frames of all its robots (≈ 8 MB) and a 10⁵-robot run 60 frames of 10⁴
of its robots.

Positions are stored as float32 (the page shows the recorded positions to ≈ 1e-7 of their
magnitude), headings as int16 (≈ 1e-4 rad), speeds as uint16 (of the run's top speed), all
frame-major (sample ``f * N + i`` is robot ``ids[i]`` at time ``t[f]``), base64-encoded.
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from swarmfield.viz.replay import Replay, extent, load_replay, run_size

#: Frames a page holds at most.
MAX_FRAMES = 1000
#: Frames a page keeps at least (as long as the run recorded that many).
MIN_FRAMES = 60
#: Robot-frames (robots × frames) a page holds at most.
MAX_SAMPLES = 600_000
#: Robots whose trails the page draws at most (evenly spread over the ids).
MAX_TRAILS = 1000
#: Length of the trails (s).
TRAIL_S = 5.0
#: Sample states in the ``state`` array.
ABSENT, ALIVE, LOST = 0, 1, 2
#: Summary metrics shown under the chart, when metrics.json has them.
SUMMARY_KEYS = (
    "final_ring_radius_mean_ft",
    "final_ring_radius_std_ft",
    "min_separation_ft",
    "min_obstacle_clearance_ft",
    "final_band_fraction",
    "final_alive_count",
    "time_to_converge_s",
    "final_center_estimate_error_max_ft",
    "leader_handover_count",
)
SERIES_LABELS = {
    "center_distance_ft": ("distance to centre, mean", "ft"),
    "min_separation_ft": ("nearest neighbour, min", "ft"),
    "speed_mean_ft_s": ("speed, mean", "ft/s"),
    "alive": ("robots alive", ""),
}


def budget(frames: int, robots: float) -> tuple[int, int]:
    """(frames, robots) a page keeps of a run that recorded ``frames`` instants of about
    ``robots`` robots each (see the module docstring)."""
    robots = max(int(math.ceil(robots)), 1)
    keep_f = min(frames, MAX_FRAMES, max(MIN_FRAMES, MAX_SAMPLES // robots))
    keep_r = min(robots, max(1, MAX_SAMPLES // max(keep_f, 1)))
    return max(keep_f, 1), keep_r


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<"))).decode()


def _floats(a: np.ndarray, digits: int = 6) -> list[Any]:
    """A JSON-safe list: rounded finite floats, None for NaN/inf."""
    out = np.round(np.asarray(a, dtype=np.float64), digits)
    return [None if not math.isfinite(v) else v for v in out.ravel().tolist()]


def build_payload(run_dir: str | Path) -> dict[str, Any]:
    """The viewer's data for the run in ``run_dir`` (JSON-serialisable)."""
    run_dir = Path(run_dir)
    frames, robots = run_size(run_dir)
    keep_f, keep_r = budget(frames, robots)
    rp = load_replay(run_dir, max_frames=keep_f, max_robots=keep_r)
    return replay_payload(rp, run_dir)


def replay_payload(rp: Replay, run_dir: Path | None = None) -> dict[str, Any]:
    """The viewer's data for a loaded replay."""
    f, n = rp.x.shape
    state = np.where(rp.present, np.where(rp.alive, ALIVE, LOST), ABSENT).astype(np.uint8)
    x = np.where(rp.present, rp.x, 0.0).astype(np.float32)
    y = np.where(rp.present, rp.y, 0.0).astype(np.float32)
    wrapped = np.angle(np.exp(1j * np.nan_to_num(rp.heading)))
    heading = np.round(wrapped / np.pi * 32767).astype(np.int16)
    sp = np.where(rp.present & np.isfinite(rp.speed), np.abs(rp.speed), 0.0)
    top = float(sp.max()) if sp.size else 0.0
    speed = np.round(sp / top * 65535 if top > 0 else sp).astype(np.uint16)
    arrays = {"x": _b64(x), "y": _b64(y), "heading": _b64(heading), "speed": _b64(speed)}
    arrays["state"] = _b64(state)
    ext = extent(rp, (0, 1))
    box = {"x0": ext[0], "x1": ext[1], "y0": ext[2], "y1": ext[3]}
    if rp.z is not None:
        arrays["z"] = _b64(np.where(rp.present, rp.z, 0.0).astype(np.float32))
        ez = extent(rp, (0, 2))
        box.update(z0=ez[2], z1=ez[3])
    groups = rp.group_names
    index = {g: i for i, g in enumerate(groups)}
    series = rp.series()
    metrics: dict[str, Any] = {}
    if run_dir is not None and (run_dir / "metrics.json").is_file():
        try:
            m = json.loads((run_dir / "metrics.json").read_text(encoding="utf-8"))
            metrics = {k: m[k] for k in SUMMARY_KEYS if isinstance(m.get(k), int | float)}
        except (OSError, ValueError):
            metrics = {}
    return {
        "name": rp.name,
        "duration": rp.duration,
        "t": _floats(rp.t, 9),
        "ids": rp.ids.astype(np.int64).tolist(),
        "is3d": rp.is3d,
        "groups": groups,
        "group_of": [index[g] for g in rp.groups] if groups else None,
        "total_robots": rp.total_robots,
        "recorded_frames": rp.recorded_frames,
        "heading_scale": math.pi / 32767,
        "speed_scale": top / 65535 if top > 0 else 1.0,
        "arrays": arrays,
        "center": [_floats(c) for c in rp.center],
        "center_heading": _floats(rp.center_heading),
        "attract": [_floats(a) for a in rp.attract],
        "band": [_floats(b) for b in rp.band],
        # 3D: the band's semi-axis vectors in the formation frame and a shell's height
        # (swarmfield.viz.replay.band_view draws the same curve).
        "band_u": [_floats(u) for u in rp.band_u] if rp.is3d else None,
        "band_w": [_floats(w) for w in rp.band_w] if rp.is3d else None,
        "band_c": _floats(rp.band_c) if rp.is3d else None,
        "obstacles": [[*map(float, c), float(r)] for c, r in rp.obstacles],
        "events": [[at, label] for at, label in rp.events],
        "waypoints": None if rp.waypoints is None else rp.waypoints.tolist(),
        "extent": box,
        "max_trails": MAX_TRAILS,
        "trail_s": TRAIL_S,
        "series": {
            k: {"label": SERIES_LABELS[k][0], "unit": SERIES_LABELS[k][1], "v": _floats(v, 4)}
            for k, v in series.items()
        },
        "metrics": metrics,
        "frames": f,
        "robots": n,
    }
