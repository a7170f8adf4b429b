"""Animations of a run: a GIF (pillow) or an MP4 (the ffmpeg that imageio-ffmpeg ships).

Each frame shows the robots with their heading (one triangle per robot, all in one
collection), their trails, the obstacles, the formation centre and its track, the band, the
attractive point, lost robots (red crosses), the scenario's events (ticks on a timeline under
the view, and a caption for a few seconds after each) and a clock. 3D runs get a top (x, y)
and a side (x, z) view. Mixed-vehicle runs colour the robots by group.

Rendering is headless (Agg, no GUI backend) and blitted: the static parts are drawn once, and
each frame redraws only the collections that move, so a 10⁴-robot run animates in seconds.
Long runs are subsampled to ``max_frames`` frames evenly spread in time; trails are drawn
through those frames, for at most :data:`MAX_TRAILS` robots evenly spread over the ids.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PatchCollection, PathCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle
from matplotlib.path import Path as MplPath
from matplotlib.transforms import IdentityTransform

from swarmfield.viz.replay import Replay, band_view, extent, load_replay, spread

#: Frames an animation has at most by default (evenly spread over the run).
MAX_FRAMES = 300
#: Robots whose trails are drawn at most (evenly spread over the ids).
MAX_TRAILS = 1000
#: Colours of a GIF's palette (at most 255: one index is kept for "unchanged").
GIF_COLORS = 64
#: Seconds an event's caption stays on screen.
EVENT_CAPTION_S = 3.0
#: A robot's triangle: points along +x, centroid at the origin; scaled to pixels.
GLYPH = np.array([[1.0, 0.0], [-0.6, 0.55], [-0.6, -0.55]]) + [0.2 / 3.0, 0.0]
_LOST = "#d62728"


def glyph_px(n: int) -> float:
    """Length (pixels at 100 dpi) of a robot's triangle: smaller as the swarm grows."""
    return float(np.clip(9.0 - 1.6 * np.log10(max(n, 1)), 2.5, 8.0))


@dataclass
class Scene:
    """The figure of an animation and the artists each frame updates.

    ``robots`` (top view): a PathCollection of one compound path per group (``colors``), a
    triangle per live robot, in pixels, turned by its heading; ``side`` (3D runs): the robots
    on the (x, z) view; ``lost``: the lost robots; ``trails``: one compound path per group of
    the last ``trail_s`` seconds of the robots ``trail_ids``; ``center``, ``band``,
    ``attract``: Line2D; ``clock``, ``caption``: Text; ``cursor``: the timeline's progress bar.
    ``group`` (N,) is each robot's index into ``colors``.
    """

    replay: Replay
    figure: Figure
    axes: list[Any]
    robots: PathCollection
    lost: Any
    trails: PathCollection
    center: Line2D
    band: Line2D
    attract: Line2D
    clock: Any
    caption: Any
    cursor: Rectangle
    colors: np.ndarray
    group: np.ndarray
    side: Any = None
    side_center: Line2D | None = None
    side_band: Line2D | None = None
    trail_s: float = 5.0
    trail_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    glyph: float = 6.0

    @property
    def dynamic(self) -> list[Any]:
        """The artists redrawn every frame, in drawing order."""
        arts = [self.trails, self.robots, self.lost, self.band, self.center, self.attract]
        if self.side is not None:
            arts += [self.side_band, self.side, self.side_center]
        return arts + [self.clock, self.caption, self.cursor]

    def update(self, k: int) -> None:
        """Set every dynamic artist to frame ``k`` of the replay."""
        rp = self.replay
        live = rp.alive[k]
        data = self.axes[0].transData
        px = data.transform(np.stack([rp.x[k], rp.y[k]], axis=1))
        size = self.glyph * self.figure.dpi / 100.0
        self.robots.set_paths(
            [triangles(px[live & (self.group == g)], rp.heading[k, live & (self.group == g)], size)
             for g in range(self.colors.shape[0])]
        )  # fmt: skip
        lost = rp.lost_index()[k]
        self.lost.set_offsets(np.stack([rp.x[k, lost], rp.y[k, lost]], axis=1))
        # Trails: the frames of the last trail_s seconds, broken where a robot is not alive.
        k0 = int(np.searchsorted(rp.t, rp.t[k] - self.trail_s, side="left"))
        paths = []
        for g in range(self.colors.shape[0]):
            ids = self.trail_ids[self.group[self.trail_ids] == g]
            if k <= k0 or ids.size == 0:
                paths.append(MplPath(np.zeros((0, 2))))
                continue
            ok = rp.alive[k0 : k + 1][:, ids]
            xy = np.stack([rp.x[k0 : k + 1][:, ids], rp.y[k0 : k + 1][:, ids]], axis=-1)
            xy[~ok] = np.nan
            paths.append(polylines(data.transform(xy.reshape(-1, 2)).reshape(xy.shape)))
        self.trails.set_paths(paths)
        cx, cy = rp.center[k, 0], rp.center[k, 1]
        self.center.set_data([cx], [cy])
        self.attract.set_data([rp.attract[k, 0]], [rp.attract[k, 1]])
        self.band.set_data(*band_points(rp, k).T)
        if self.side is not None:
            self.side.set_offsets(np.stack([rp.x[k, live], rp.z[k, live]], axis=1))
            self.side.set_facecolor(self.colors[self.group[live]])
            self.side_center.set_data([cx], [rp.center[k, 2]])
            self.side_band.set_data(*band_view(rp, k, (0, 2)).T)
        self.clock.set_text(f"t = {rp.t[k]:6.1f} s / {rp.duration:.1f} s   {int(live.sum())} alive")
        recent = [
            f"t = {at:g} s: {lbl}"
            for at, lbl in rp.events
            if 0.0 <= rp.t[k] - at <= EVENT_CAPTION_S
        ]
        self.caption.set_text("\n".join(recent))
        self.cursor.set_width(max(rp.t[k] - rp.t[0], 0.0))

    def drawn(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions (n, 2) in ft and headings (n,) in rad of the robots the top view draws
        now, read back from the triangles' vertices (for tests and checks)."""
        verts = [p.vertices for p in self.robots.get_paths() if len(p.vertices)]
        if not verts:
            return np.zeros((0, 2)), np.zeros(0)
        tri = np.concatenate(verts).reshape(-1, 4, 2)[:, :3]
        centroid = tri.mean(axis=1)
        tip = tri[:, 0] - centroid
        xy = self.axes[0].transData.inverted().transform(centroid)
        return xy, np.arctan2(tip[:, 1], tip[:, 0])


def triangles(px: np.ndarray, heading: np.ndarray, size: float) -> MplPath:
    """One compound path of a triangle per robot: centroids ``px`` (n, 2) in pixels, pointing
    along ``heading`` (n,) rad, ``size`` pixels long."""
    c, s = np.cos(heading), np.sin(heading)
    g = GLYPH * size
    vx = px[:, None, 0] + c[:, None] * g[:, 0] - s[:, None] * g[:, 1]
    vy = px[:, None, 1] + s[:, None] * g[:, 0] + c[:, None] * g[:, 1]
    verts = np.zeros((px.shape[0], 4, 2))
    verts[:, :3, 0], verts[:, :3, 1] = vx, vy
    one = [MplPath.MOVETO, MplPath.LINETO, MplPath.LINETO, MplPath.CLOSEPOLY]
    codes = np.tile(np.array(one, dtype=MplPath.code_type), px.shape[0])
    return MplPath(verts.reshape(-1, 2), codes)


def polylines(xy: np.ndarray) -> MplPath:
    """One compound path of the polylines ``xy`` (K points, M lines, 2); NaN points break a
    line."""
    k, m = xy.shape[:2]
    codes = np.full((m, k), MplPath.LINETO, dtype=MplPath.code_type)
    codes[:, 0] = MplPath.MOVETO
    return MplPath(np.ascontiguousarray(xy.transpose(1, 0, 2)).reshape(-1, 2), codes.ravel())


def band_points(rp: Replay, k: int, n: int = 96) -> np.ndarray:
    """The band of frame ``k`` in the top view: (n, 2) points (ft) of the recorded band turned
    by the formation heading about the centre (:func:`swarmfield.viz.replay.band_view`); NaN
    when there is no band."""
    return band_view(rp, k, (0, 1), n)


def group_colors(rp: Replay) -> tuple[np.ndarray, np.ndarray]:
    """(G, 4) RGBA, one per group (one colour when the run has no groups), and (N,) each
    robot's group index."""
    from matplotlib.colors import to_rgba_array

    names = rp.group_names or [""]
    palette = to_rgba_array([f"C{i % 10}" for i in range(len(names))])
    index = {g: i for i, g in enumerate(names)}
    return palette, np.array([index.get(g, 0) for g in rp.groups], dtype=np.int64)


def build_scene(rp: Replay, *, trail: float = 5.0, dpi: float = 100.0) -> Scene:
    """The figure and artists of an animation of ``rp`` (frame 0 is not yet set).

    The figure is 6.4 in wide (two 5.12 in views for 3D runs), as tall as the run's extent
    asks (from 0.35 to 1.25 of the width), in whole multiples of 16 pixels (for video codecs).
    """
    side = rp.is3d
    x0, x1, y0, y1 = extent(rp, (0, 1))
    view_w = 5.12 if side else 6.4
    ratio = (y1 - y0) / (x1 - x0)
    if side:
        z0, z1 = extent(rp, (0, 2))[2:]
        ratio = max(ratio, (z1 - z0) / (x1 - x0))
    ratio = float(np.clip(ratio, 0.35, 1.25))
    width = _px(view_w * (2 if side else 1), dpi)
    view_h = (view_w - 0.8) * ratio + 0.8  # the axes' width less the tick labels, + title
    height = _px(view_h + 0.5, dpi)
    fig = Figure(figsize=(width, height), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 2 if side else 1, height_ratios=[view_h, 0.5])
    ax = fig.add_subplot(grid[0, 0])
    axes = [ax]
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (ft)")
    ax.set_ylabel("y (ft)")
    ax.set_title(f"{rp.name}" + (" — top" if side else ""), fontsize=10)
    _static(ax, rp, (0, 1))
    colors, group = group_colors(rp)
    n = rp.ids.size
    robots = PathCollection(
        [], transform=IdentityTransform(), facecolors=colors, edgecolors="none", zorder=5,
        animated=True,
    )  # fmt: skip
    ax.add_collection(robots)
    lost = ax.scatter(
        [], [], marker="x", s=36 if n < 1000 else 8, c=_LOST, lw=1.5, zorder=6, animated=True
    )
    trail_ids = spread(n, MAX_TRAILS) if trail > 0 else np.zeros(0, dtype=np.int64)
    trails = PathCollection(
        [], transform=IdentityTransform(), facecolors="none", edgecolors=colors,
        alpha=0.45, linewidths=0.8 if n < 1000 else 0.4, zorder=3, animated=True,
    )  # fmt: skip
    ax.add_collection(trails)
    (center,) = ax.plot([], [], "k+", ms=10, mew=1.5, zorder=7, animated=True)
    (band,) = ax.plot([], [], "k:", lw=1.0, zorder=4, animated=True)
    (attract,) = ax.plot([], [], "*", color="C2", ms=10, zorder=7, animated=True)
    clock = ax.text(
        0.02, 0.98, "", transform=ax.transAxes, va="top", family="monospace", fontsize=9,
        animated=True,
    )  # fmt: skip
    caption = ax.text(
        0.98, 0.98, "", transform=ax.transAxes, va="top", ha="right", fontsize=9,
        color=_LOST, animated=True,
    )  # fmt: skip
    if len(rp.group_names) > 1:
        from matplotlib.patches import Patch

        ax.legend(
            handles=[Patch(color=colors[i], label=g) for i, g in enumerate(rp.group_names)],
            loc="lower right",
            fontsize=8,
        )
    side_art = side_center = side_band = None
    if side:
        ax2 = fig.add_subplot(grid[0, 1])
        axes.append(ax2)
        ax2.set_xlim(x0, x1)
        ax2.set_ylim(z0, z1)
        ax2.set_aspect("equal", adjustable="box")
        ax2.set_xlabel("x (ft)")
        ax2.set_ylabel("z (ft)")
        ax2.set_title(f"{rp.name} — side", fontsize=10)
        _static(ax2, rp, (0, 2))
        side_art = ax2.scatter([], [], s=8 if n < 1000 else 1.5, zorder=5, animated=True)
        (side_center,) = ax2.plot([], [], "k+", ms=10, mew=1.5, zorder=7, animated=True)
        (side_band,) = ax2.plot([], [], "k:", lw=1.0, zorder=4, animated=True)
    tl = fig.add_subplot(grid[1, :])
    cursor = _timeline(tl, rp)
    scene = Scene(
        replay=rp,
        figure=fig,
        axes=axes,
        robots=robots,
        lost=lost,
        trails=trails,
        center=center,
        band=band,
        attract=attract,
        clock=clock,
        caption=caption,
        cursor=cursor,
        colors=colors,
        group=group,
        side=side_art,
        side_center=side_center,
        side_band=side_band,
        trail_s=float(trail),
        trail_ids=trail_ids,
        glyph=glyph_px(n),
    )
    # Lay the figure out once, then freeze it: every later draw (and so the pixel positions
    # of the robots, computed from transData) is the same.
    fig.canvas.draw()
    fig.set_layout_engine("none")
    return scene


def _px(inches: float, dpi: float) -> float:
    """``inches`` rounded so that it makes a whole multiple of 16 pixels at ``dpi``."""
    return max(16.0, round(inches * dpi / 16.0) * 16.0) / dpi


def _static(ax, rp: Replay, axes: tuple[int, int]) -> None:
    """Obstacles, the planned path and the centre's whole track (drawn once)."""
    a, b = axes
    discs = [Circle((c[a], c[b]), r) for c, r in rp.obstacles if len(c) > max(a, b)]
    if discs:
        ax.add_collection(PatchCollection(discs, facecolor="0.45", alpha=0.7, zorder=2))
    if rp.waypoints is not None and rp.waypoints.shape[1] > max(a, b):
        ax.plot(rp.waypoints[:, a], rp.waypoints[:, b], "-.", color="0.5", lw=0.8, zorder=1)
    if rp.center.shape[1] > max(a, b):
        ax.plot(rp.center[:, a], rp.center[:, b], "--", color="0.35", lw=0.8, zorder=1)


def _timeline(tl, rp: Replay) -> Rectangle:
    """The time axis under the view: event ticks (static) and a progress bar (returned)."""
    t0, t1 = float(rp.t[0]), float(max(rp.duration, rp.t[0] + 1e-9))
    tl.set_xlim(t0, t1)
    tl.set_ylim(0, 1)
    tl.set_yticks([])
    tl.tick_params(axis="x", labelsize=7)
    for side in ("top", "right", "left"):
        tl.spines[side].set_visible(False)
    for at, _ in rp.events:
        tl.axvline(at, color=_LOST, lw=1.5)
    cursor = Rectangle((t0, 0.25), 0.0, 0.5, color="C0", alpha=0.6, animated=True)
    tl.add_patch(cursor)
    return cursor


def render(scene: Scene, frames: np.ndarray | None = None) -> Iterator[np.ndarray]:
    """RGB images (H, W, 3) uint8 of ``frames`` (default: every frame of the replay),
    blitting over the static background drawn once."""
    canvas = scene.figure.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(scene.figure.bbox)
    for k in range(scene.replay.t.size) if frames is None else frames:
        scene.update(int(k))
        canvas.restore_region(background)
        for art in scene.dynamic:
            scene.figure.draw_artist(art)
        yield np.asarray(canvas.buffer_rgba())[:, :, :3].copy()


Format = Literal["gif", "mp4"]


def animate(
    run_dir: str | Path,
    out: str | Path | None = None,
    *,
    fmt: Format | None = None,
    fps: float = 20.0,
    trail: float = 5.0,
    max_frames: int = MAX_FRAMES,
    dpi: float = 100.0,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Write an animation of the run in ``run_dir`` and return its path.

    Parameters
    ----------
    run_dir : a run directory.
    out : file to write (default ``run_dir/animation.<fmt>``); written atomically.
    fmt : "gif" or "mp4" (default: from ``out``'s suffix, else gif).
    fps : frames per second of the animation.
    trail : length of the trails (s of simulated time); 0 draws none.
    max_frames : at most this many frames, evenly spread over the run.
    dpi : resolution; the figure is 6.4 in tall (10.24 × 6.4 in for 3D runs).
    progress : called with (frames done, frames in all) while rendering.
    """
    run_dir = Path(run_dir)
    fmt = _format(out, fmt)
    target = Path(out) if out is not None else run_dir / f"animation.{fmt}"
    if not fps > 0:
        raise ValueError(f"fps {fps}: must be > 0")
    if trail < 0:
        raise ValueError(f"trail {trail}: must be >= 0 s")
    if max_frames < 1:
        raise ValueError(f"max_frames {max_frames}: must be >= 1")
    rp = load_replay(run_dir, max_frames=max_frames)
    scene = build_scene(rp, trail=trail, dpi=dpi)
    from swarmfield.record.atomic import atomic_write

    if fmt == "gif":
        # The palette of the first, middle and last frames covers every colour drawn.
        f = rp.t.size
        palette = gif_palette(list(render(scene, sorted({0, f // 2, f - 1}))))
    images = render(scene)
    if progress is not None:
        images = _counted(images, rp.t.size, progress)
    if fmt == "gif":
        atomic_write(target, lambda p: _write_gif(p, images, fps, palette))
    else:
        atomic_write(target, lambda p: _write_mp4(p, images, fps))
    return target


def _format(out: str | Path | None, fmt: str | None) -> Format:
    if fmt is None:
        suffix = Path(out).suffix.lower().lstrip(".") if out is not None else ""
        fmt = suffix if suffix in ("gif", "mp4") else "gif"
    if fmt not in ("gif", "mp4"):
        raise ValueError(f"format {fmt!r}: allowed: gif, mp4")
    return fmt  # type: ignore[return-value]


def _counted(images: Iterator[np.ndarray], total: int, cb: Callable[[int, int], None]):
    for i, img in enumerate(images, start=1):
        yield img
        cb(i, total)


def gif_palette(samples: list[np.ndarray]) -> Any:
    """A P-mode image whose palette (:data:`GIF_COLORS` colours) fits the RGB ``samples``."""
    from PIL import Image

    h, w = samples[0].shape[:2]
    strip = Image.fromarray(np.concatenate(samples, axis=0).reshape(h * len(samples), w, 3))
    return strip.quantize(colors=GIF_COLORS, method=Image.Quantize.MEDIANCUT)


def _write_gif(path: Path, images: Iterator[np.ndarray], fps: float, palette: Any) -> None:
    """A looping GIF: one palette for every frame, and each frame after the first stores only
    the pixels that changed (the others are transparent and show the frame before), which
    makes the file several times smaller. Frames are quantised as they come (1 byte a pixel
    is kept, not 3)."""
    from PIL import Image

    colors = palette.getpalette() or []
    clear = len(colors) // 3  # an index no colour uses
    out: list[Any] = []
    before = None
    for img in images:
        now = np.asarray(Image.fromarray(img).quantize(palette=palette, dither=Image.Dither.NONE))
        if before is None:
            frame = Image.fromarray(now, "P")
        else:
            frame = Image.fromarray(np.where(now == before, clear, now).astype(np.uint8), "P")
        frame.putpalette(colors)
        out.append(frame)
        before = now
    if not out:
        raise ValueError("no frames to write")
    out[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=out[1:],
        duration=int(round(1000.0 / fps)),
        loop=0,
        optimize=False,
        disposal=1,
        transparency=clear,
    )


def _write_mp4(path: Path, images: Iterator[np.ndarray], fps: float) -> None:
    """H.264 (yuv420p, plays everywhere) through the ffmpeg binary imageio-ffmpeg ships."""
    import imageio_ffmpeg

    first = next(images, None)
    if first is None:
        raise ValueError("no frames to write")
    h, w = first.shape[:2]
    writer = imageio_ffmpeg.write_frames(
        str(path),
        (w, h),
        fps=fps,
        codec="libx264",
        pix_fmt_out="yuv420p",
        macro_block_size=2,
        output_params=["-f", "mp4", "-movflags", "+faststart"],
        ffmpeg_log_level="error",
    )
    writer.send(None)
    try:
        writer.send(np.ascontiguousarray(first))
        for img in images:
            writer.send(np.ascontiguousarray(img))
    finally:
        writer.close()
