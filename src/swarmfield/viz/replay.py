"""A run directory as frames to draw: what ``swarmfield animate`` and the viewer replay.

:func:`load_replay` reads a run's ``trajectory/`` and ``reference/`` datasets (Parquet) and its
``scenario.toml`` into dense per-frame arrays, choosing at most ``max_frames`` recorded instants
evenly spread over the run and at most ``max_robots`` robots evenly spread over the ids (all
robots in every chosen frame are kept when they fit). It reads only the rows of the chosen
frames, so a long 10⁴-robot run costs what is drawn, not what was recorded.

Optional columns are used when present and never required: ``z`` (3D runs) and ``group``
(mixed-vehicle runs) in the trajectory; ``center_z`` and the formation in force per frame
(``ring_radius``, ``d_c``, ``band_x``, ``band_y``: the band's semi-axes in the formation frame,
turned by ``heading`` about the centre) in the reference. Without the band columns the band is
computed from the scenario (its initial formation), when the scenario validates.

The scenario file is read as plain TOML (obstacles, events, the planned path), so run
directories written by newer versions still replay.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as ds

#: Columns of the trajectory a replay reads (those of them that exist).
TRAJECTORY_COLUMNS = ("t", "robot", "x", "y", "z", "heading", "speed", "alive", "nearest", "group")
#: Columns of ``groups/`` a replay reads for the band in 3D (those of them that exist).
GROUP_COLUMNS = (
    "t",
    "group",
    "ring_radius",
    "band_x",
    "band_y",
    "band_z",
    "normal_x",
    "normal_y",
    "normal_z",
    "shape",
)
#: Columns of the reference a replay reads (those of them that exist).
REFERENCE_COLUMNS = (
    "t",
    "center_x",
    "center_y",
    "center_z",
    "heading",
    "attract_x",
    "attract_y",
    "alive_count",
    "ring_radius",
    "band_x",
    "band_y",
)


@dataclass
class Replay:
    """The frames of a run, as dense arrays (F frames × N robots; NaN / False where a robot has
    no row in a frame).

    Attributes
    ----------
    name : the scenario's name.
    t : (F,) frame times (s), increasing.
    duration : the last recorded time (s).
    ids : (N,) robot ids, increasing.
    x, y : (F, N) positions (ft); ``z`` (F, N) in 3D runs, else None.
    heading : (F, N) heading (rad); speed : (F, N) speed (ft/s).
    present : (F, N) the robot has a row in the frame; alive : (F, N) it is alive (lost robots
        keep their last position with alive False).
    nearest : (F, N) distance to the nearest neighbour (ft), NaN when unknown.
    groups : (N,) each robot's group name ("" when the run has no groups); group_names: the
        distinct names in order of first appearance.
    center : (F, 2) or (F, 3) formation centre (ft); center_heading : (F,) (rad).
    attract : (F, 2) attractive point (ft), NaN when there is none.
    band : (F, 2) band semi-axes (ft) in the formation frame; NaN where there is no band.
    band_u, band_w : (F, 3) the band's two semi-axis vectors (ft) in the formation frame: the
        ring is centre + R(heading)(u cos s + w sin s), s in [0, 2π) (a tilted 3D ring's lie
        in its plane; a shell's are its horizontal axes); band_c : (F,) a shell's vertical
        semi-axis (ft), NaN for a ring (see :func:`band_view`).
    obstacles : list of (centre, radius), ft.
    events : list of (time s, label).
    waypoints : (K, 2+) planned path (ft) or None.
    total_robots : how many robots the run has (``ids`` may be a subset).
    recorded_frames : how many instants the run recorded (``t`` may be a subset).
    """

    name: str
    t: np.ndarray
    duration: float
    ids: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray | None
    heading: np.ndarray
    speed: np.ndarray
    present: np.ndarray
    alive: np.ndarray
    nearest: np.ndarray
    groups: np.ndarray
    group_names: list[str]
    center: np.ndarray
    center_heading: np.ndarray
    attract: np.ndarray
    band: np.ndarray
    obstacles: list[tuple[tuple[float, ...], float]] = field(default_factory=list)
    events: list[tuple[float, str]] = field(default_factory=list)
    waypoints: np.ndarray | None = None
    total_robots: int = 0
    recorded_frames: int = 0
    band_u: np.ndarray | None = None
    band_w: np.ndarray | None = None
    band_c: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.band_u is None or self.band_w is None:  # a plane band from its semi-axes
            f = self.band.shape[0]
            self.band_u, self.band_w = np.zeros((f, 3)), np.zeros((f, 3))
            self.band_u[:, 0], self.band_w[:, 1] = self.band[:, 0], self.band[:, 1]
        if self.band_c is None:
            self.band_c = np.full(self.band.shape[0], np.nan)

    @property
    def is3d(self) -> bool:
        """True for a 3D run (the trajectory has ``z``)."""
        return self.z is not None

    def series(self) -> dict[str, np.ndarray]:
        """Per-frame summaries of the drawn robots, each (F,): ``alive`` (count),
        ``center_distance_ft`` (mean distance of the live robots to the centre),
        ``min_separation_ft`` (least ``nearest``) and ``speed_mean_ft_s``; NaN where no robot
        is alive."""
        alive = self.alive
        count = alive.sum(axis=1).astype(np.float64)
        d2 = (self.x - self.center[:, :1]) ** 2 + (self.y - self.center[:, 1:2]) ** 2
        if self.z is not None and self.center.shape[1] > 2:
            d2 = d2 + (self.z - self.center[:, 2:3]) ** 2
        near = np.where(alive & np.isfinite(self.nearest), self.nearest, np.inf)
        with np.errstate(invalid="ignore", divide="ignore"):
            dist = np.where(alive, np.sqrt(d2), 0.0).sum(axis=1) / count
            speed = np.where(alive, self.speed, 0.0).sum(axis=1) / count
        sep = near.min(axis=1) if near.size else np.full(len(self.t), np.inf)
        return {
            "alive": count,
            "center_distance_ft": dist,
            "min_separation_ft": np.where(np.isfinite(sep), sep, np.nan),
            "speed_mean_ft_s": speed,
        }

    def lost_index(self) -> np.ndarray:
        """(F, N) robots drawn as lost: a row in the frame and not alive."""
        return self.present & ~self.alive


def spread(n: int, k: int) -> np.ndarray:
    """At most ``k`` indices evenly spread over ``range(n)``, first and last included."""
    if k <= 0 or n <= 0:
        return np.zeros(0, dtype=np.int64)
    if n <= k:
        return np.arange(n, dtype=np.int64)
    return np.unique(np.linspace(0, n - 1, k).round().astype(np.int64))


def dataset_files(run_dir: Path, name: str) -> list[str]:
    """The Parquet files of ``run_dir/name``: those the manifest commits when there is one,
    else every ``*.parquet`` file in the folder (a run directory written by another tool)."""
    if (run_dir / "manifest.json").is_file():
        from swarmfield.record.recorder import committed_files

        files = [str(f) for f in committed_files(run_dir, name)]
        if files:
            return files
    folder = run_dir / name
    if not folder.is_dir():
        raise FileNotFoundError(f"{run_dir}: no {name}/ dataset (is it a swarmfield run?)")
    return sorted(str(f) for f in folder.glob("*.parquet") if not f.name.startswith("."))


def _read(run_dir: Path, name: str, columns: tuple[str, ...], times=None) -> pa.Table:
    files = dataset_files(run_dir, name)
    if not files:
        raise FileNotFoundError(f"{run_dir}: {name}/ holds no recorded frames")
    data = ds.dataset(files, format="parquet")
    cols = [c for c in columns if c in data.schema.names]
    filt = None if times is None else pc.field("t").isin(pa.array(times, type=pa.float64()))
    return data.to_table(columns=cols, filter=filt)


def _column(table: pa.Table, name: str, default: float = np.nan) -> np.ndarray:
    if name not in table.column_names:
        return np.full(table.num_rows, default, dtype=np.float64)
    col = table.column(name)
    return np.asarray(col.to_numpy(zero_copy_only=False), dtype=np.float64)


def run_size(run_dir: str | Path) -> tuple[int, float]:
    """(recorded instants, mean robots per instant) of a run, from the datasets' metadata."""
    run_dir = Path(run_dir)
    frames = ds.dataset(dataset_files(run_dir, "reference"), format="parquet").count_rows()
    rows = ds.dataset(dataset_files(run_dir, "trajectory"), format="parquet").count_rows()
    return int(frames), rows / max(frames, 1)


def read_scenario_toml(run_dir: Path) -> dict[str, Any]:
    """``run_dir/scenario.toml`` as plain TOML ({} when absent)."""
    path = run_dir / "scenario.toml"
    if not path.is_file():
        return {}
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def event_label(event: dict[str, Any]) -> str:
    """A short label for a scenario event: its kind and what it names (``remove 3, 7``)."""
    parts = []
    for key, value in event.items():
        if key == "at":
            continue
        if isinstance(value, list) and all(isinstance(v, int | float) for v in value):
            parts.append(f"{key} {', '.join(f'{v:g}' for v in value)}")
        elif isinstance(value, dict):
            parts.append(f"{key} {', '.join(f'{k}={v}' for k, v in value.items())}")
        elif isinstance(value, list):
            parts.append(f"{key} ({len(value)})")
        else:
            parts.append(f"{key} {value}")
    return "; ".join(parts) or "event"


def _scenario_band(run_dir: Path) -> tuple[float, float] | None:
    """Band semi-axes (ft) of the scenario's initial formation, or None (no band, or a
    scenario that does not validate under this version)."""
    import warnings

    try:
        from swarmfield.fields.formation import ring_radius
        from swarmfield.scenario.build import build_formation
        from swarmfield.scenario.load import load_scenario
        from swarmfield.viz.formation import band_outline

        with warnings.catch_warnings():  # the run's own load already reported them
            warnings.simplefilter("ignore")
            formation = build_formation(load_scenario(run_dir / "scenario.toml"))
        ring = float(ring_radius(formation))
        if not ring > 0:
            return None
        # The outline at s = 0 and s = π/2 lies on the two semi-axes.
        pts = band_outline(np.zeros(2), 0.0, formation, ring, n=5)
        return float(pts[0, 0]), float(pts[1, 1])
    except Exception:
        return None


def load_replay(
    run_dir: str | Path, *, max_frames: int | None = None, max_robots: int | None = None
) -> Replay:
    """Read the frames of the run in ``run_dir`` (see the module docstring).

    Parameters
    ----------
    run_dir : a run directory (``swarmfield run --out DIR``).
    max_frames : at most this many recorded instants, evenly spread, first and last included
        (None: all).
    max_robots : at most this many robots, evenly spread over the ids (None: all).
    """
    run_dir = Path(run_dir)
    ref = _read(run_dir, "reference", REFERENCE_COLUMNS)
    ref = ref.sort_by("t")
    t_all = _column(ref, "t")
    t_all, first = np.unique(t_all, return_index=True)
    pick = spread(t_all.size, max_frames if max_frames is not None else t_all.size)
    times = t_all[pick]
    rows = first[pick]
    traj = _read(run_dir, "trajectory", TRAJECTORY_COLUMNS, times=times)
    robot_all = np.asarray(traj.column("robot").to_numpy(), dtype=np.int64)
    all_ids = np.unique(robot_all)
    ids = all_ids[spread(all_ids.size, max_robots if max_robots is not None else all_ids.size)]
    keep = np.isin(robot_all, ids)
    if not keep.all():
        traj = traj.filter(pa.array(keep))
        robot_all = robot_all[keep]
    fi = np.searchsorted(times, _column(traj, "t"))
    ri = np.searchsorted(ids, robot_all)
    shape = (times.size, ids.size)

    def dense(name: str, fill: float = np.nan) -> np.ndarray:
        out = np.full(shape, fill, dtype=np.float64)
        out[fi, ri] = _column(traj, name, fill)
        return out

    present = np.zeros(shape, dtype=bool)
    present[fi, ri] = True
    alive = np.zeros(shape, dtype=bool)
    if "alive" in traj.column_names:
        alive[fi, ri] = np.asarray(traj.column("alive").to_numpy(zero_copy_only=False), bool)
    else:
        alive = present.copy()
    groups = np.full(ids.size, "", dtype=object)
    if "group" in traj.column_names:
        g = np.asarray(traj.column("group").to_pylist(), dtype=object)
        # Each robot's group as of its first row in the chosen frames.
        order = np.lexsort((fi, ri))
        seen = np.unique(ri[order], return_index=True)[1]
        groups[ri[order][seen]] = [("" if v is None else str(v)) for v in g[order][seen]]
    names = list(dict.fromkeys(groups.tolist())) if "group" in traj.column_names else []

    ref_rows = ref.take(pa.array(rows))
    cx, cy = _column(ref_rows, "center_x"), _column(ref_rows, "center_y")
    center = np.stack([cx, cy], axis=1)
    if "z" in traj.column_names:
        cz = _column(ref_rows, "center_z", 0.0)
        center = np.stack([cx, cy, np.where(np.isfinite(cz), cz, 0.0)], axis=1)
    band = np.full((times.size, 2), np.nan)
    if "band_x" in ref_rows.column_names and "band_y" in ref_rows.column_names:
        band[:, 0], band[:, 1] = _column(ref_rows, "band_x"), _column(ref_rows, "band_y")
        if "ring_radius" in ref_rows.column_names:
            band[~(_column(ref_rows, "ring_radius") > 0)] = np.nan
    else:
        axes = _scenario_band(run_dir)
        if axes is not None:
            band[:] = axes

    band_u = band_w = band_c = None
    if "z" in traj.column_names:
        band_u, band_w, band_c = _band_3d(run_dir, times, band)

    sc = read_scenario_toml(run_dir)
    obstacles = [
        (tuple(float(c) for c in o.get("center", ())), float(o.get("radius", 0.0)))
        for o in sc.get("obstacles", []) or []
        if isinstance(o, dict)
    ]
    events = sorted(
        (float(e["at"]), event_label(e))
        for e in sc.get("events", []) or []
        if isinstance(e, dict) and "at" in e
    )
    wp = (sc.get("path") or {}).get("waypoints") if isinstance(sc.get("path"), dict) else None
    name = sc.get("name") or _metrics_name(run_dir) or run_dir.name
    return Replay(
        name=str(name),
        t=times,
        duration=float(t_all[-1]) if t_all.size else 0.0,
        ids=ids,
        x=dense("x"),
        y=dense("y"),
        z=dense("z") if "z" in traj.column_names else None,
        heading=dense("heading", 0.0),
        speed=dense("speed"),
        present=present,
        alive=alive,
        nearest=dense("nearest"),
        groups=groups,
        group_names=names,
        center=center,
        center_heading=np.nan_to_num(_column(ref_rows, "heading", 0.0)),
        attract=np.stack([_column(ref_rows, "attract_x"), _column(ref_rows, "attract_y")], 1),
        band=band,
        obstacles=obstacles,
        events=events,
        waypoints=None if not wp else np.asarray(wp, dtype=np.float64),
        total_robots=int(all_ids.size),
        recorded_frames=int(t_all.size),
        band_u=band_u,
        band_w=band_w,
        band_c=band_c,
    )


def _band_3d(
    run_dir: Path, times: np.ndarray, band: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | tuple[None, None, None]:
    """The band's semi-axis vectors (F, 3) ×2 and a shell's vertical semi-axis (F,) at
    ``times``, from the first group's rows of ``groups/`` (its formation in force: semi-axes,
    plane normal, shape); (None, None, None) for a run without them (a level ring is then
    drawn from ``band``)."""
    from swarmfield.fields.formation import plane_basis

    try:
        if not dataset_files(run_dir, "groups"):
            return None, None, None
    except FileNotFoundError:  # written by another tool, or before groups/ existed
        return None, None, None
    g = _read(run_dir, "groups", GROUP_COLUMNS, times=times)
    need = {"band_x", "band_y", "band_z", "normal_x", "normal_y", "normal_z", "shape"}
    if g.num_rows == 0 or not need <= set(g.column_names):
        return None, None, None
    first = g.column("group")[0].as_py()
    g = g.filter(pc.equal(g.column("group"), first)).sort_by("t")
    gt = _column(g, "t")
    k = np.clip(np.searchsorted(gt, times), 0, max(gt.size - 1, 0))
    if gt.size == 0 or not np.array_equal(gt[k], times):
        return None, None, None
    a, b, c = (_column(g, f"band_{x}")[k] for x in "xyz")
    normal = np.stack([_column(g, f"normal_{x}")[k] for x in "xyz"], axis=1)
    shell = np.array([v == "shell" for v in g.column("shape").to_pylist()])[k]
    f = times.size
    u, w = np.zeros((f, 3)), np.zeros((f, 3))
    u[:, 0], w[:, 1] = a, b
    for i in np.flatnonzero(~shell & np.all(np.isfinite(normal), axis=1)):
        if np.linalg.norm(normal[i]) > 0:
            e1, e2, _ = plane_basis(normal[i])
            u[i], w[i] = a[i] * e1, b[i] * e2
    bad = ~(np.isfinite(band).all(axis=1))  # no band in force (limiting functions off)
    u[bad] = w[bad] = np.nan
    return u, w, np.where(shell & ~bad, c, np.nan)


def band_view(rp: Replay, k: int, axes: tuple[int, int] = (0, 1), n: int = 96) -> np.ndarray:
    """The band of frame ``k`` as seen in the view of world axes ``axes`` ((0, 1) top,
    (0, 2) side): (n, 2) points (ft); one NaN point when there is no band.

    A ring is centre + R(heading)(u cos s + w sin s) projected; a shell in a side view is its
    outline, the ellipse of its horizontal extent along the view's axis and its vertical
    semi-axis.
    """
    u, w, c = rp.band_u[k], rp.band_w[k], rp.band_c[k]
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(w))) or not (
        np.linalg.norm(u) > 0 and np.linalg.norm(w) > 0
    ):
        return np.full((1, 2), np.nan)
    h = rp.center_heading[k]
    rot = np.array([[np.cos(h), -np.sin(h), 0.0], [np.sin(h), np.cos(h), 0.0], [0.0, 0.0, 1.0]])
    s = np.linspace(0.0, 2.0 * np.pi, n)
    center = np.zeros(3)
    center[: rp.center.shape[1]] = rp.center[k]
    i, j = axes
    if np.isfinite(c) and 2 in axes:  # a shell seen from the side: its silhouette
        horiz = i if j == 2 else j
        ext = float(np.hypot((rot @ u)[horiz], (rot @ w)[horiz]))
        out = np.empty((n, 2))
        out[:, 0 if horiz == i else 1] = center[horiz] + ext * np.cos(s)
        out[:, 1 if horiz == i else 0] = center[2] + c * np.sin(s)
        return out
    pts = center + (np.outer(np.cos(s), rot @ u) + np.outer(np.sin(s), rot @ w))
    return pts[:, [i, j]]


def _metrics_name(run_dir: Path) -> str | None:
    try:
        return json.loads((run_dir / "metrics.json").read_text(encoding="utf-8")).get("scenario")
    except (OSError, ValueError, AttributeError):
        return None


def extent(rp: Replay, axes: tuple[int, int] = (0, 1), margin: float = 0.06) -> tuple:
    """(lo0, hi0, lo1, hi1): the box (ft) holding every drawn robot, the centre's track, the
    attractive point and the obstacles on the two coordinate ``axes`` (0 x, 1 y, 2 z)."""
    coords = {0: rp.x, 1: rp.y, 2: rp.z}
    cols = []
    for a in axes:
        vals = [coords[a][rp.present]]
        if a < rp.center.shape[1]:
            vals.append(rp.center[:, a])
        if a < 2:
            vals.append(rp.attract[:, a])
        for c, r in rp.obstacles:
            if a < len(c):
                vals.append(np.array([c[a] - r, c[a] + r]))
        v = np.concatenate([np.asarray(x, dtype=np.float64).ravel() for x in vals])
        v = v[np.isfinite(v)]
        cols.append((float(v.min()), float(v.max())) if v.size else (-1.0, 1.0))
    span = max(max(hi - lo for lo, hi in cols), 1.0)
    out: list[float] = []
    for lo, hi in cols:
        out += [lo - margin * span, hi + margin * span]
    return tuple(out)
