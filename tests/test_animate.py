"""Animations: the frames' artists hold the recorded data; GIF and MP4 files come out whole.

Frames are checked on their artists (positions and headings read back from the triangles,
lost markers, band, clock, captions), never on pixels.
"""

from __future__ import annotations

import numpy as np
import pytest
from synthetic_runs import recorded, write_run

from swarmfield.viz import animate as anim
from swarmfield.viz.replay import load_replay, spread

EVENTS = [{"at": 4.0, "remove": [2]}, {"at": 7.0, "split": {"into": 2}}]


@pytest.fixture(scope="module")
def run2d(tmp_path_factory):
    return write_run(tmp_path_factory.mktemp("r2"), n=6, lost={2: 4.0}, events=EVENTS)


@pytest.fixture(scope="module")
def run3d(tmp_path_factory):
    groups = ["air", "air", "ground", "ground", "ground", "air"]
    return write_run(tmp_path_factory.mktemp("r3"), n=6, dim=3, groups=groups, lost={4: 2.0})


def test_each_frame_draws_the_recorded_robots_with_their_headings(run2d):
    rec = recorded(run2d)
    scene = anim.build_scene(load_replay(run2d))
    for k in (0, 5, 12, 20):
        scene.update(k)
        t = scene.replay.t[k]
        rows = rec[(rec["t"] == t) & rec["alive"]]
        xy, heading = scene.drawn()
        np.testing.assert_allclose(xy, rows[["x", "y"]].to_numpy(), atol=1e-9)
        dh = np.angle(np.exp(1j * (heading - rows["heading"].to_numpy())))
        np.testing.assert_allclose(dh, 0.0, atol=1e-9)
        gone = rec[(rec["t"] == t) & ~rec["alive"]]
        np.testing.assert_allclose(scene.lost.get_offsets(), gone[["x", "y"]].to_numpy())
        assert f"{t:6.1f} s" in scene.clock.get_text()
        assert f"{len(rows)} alive" in scene.clock.get_text()


def test_band_is_the_recorded_ellipse_about_the_centre(run2d):
    scene = anim.build_scene(load_replay(run2d))
    scene.update(8)
    bx, by = scene.band.get_data()
    cx = 0.5 * scene.replay.t[8]  # the synthetic centre drifts at 0.5 ft/s, heading 0
    # every point lies on (x/12)^2 + (y/8)^2 = 1 (band_x = 12, band_y = 8 ft)
    np.testing.assert_allclose(((bx - cx) / 12.0) ** 2 + (by / 8.0) ** 2, 1.0, atol=1e-9)
    assert scene.center.get_data()[0][0] == pytest.approx(cx)
    assert scene.attract.get_data()[0][0] == pytest.approx(cx + 8.0)


def test_events_are_marked_and_captioned_for_a_few_seconds(run2d):
    scene = anim.build_scene(load_replay(run2d))
    tl = scene.figure.axes[-1]
    ticks = sorted(ln.get_xdata()[0] for ln in tl.get_lines())
    assert ticks == [4.0, 7.0]
    t = scene.replay.t
    scene.update(int(np.searchsorted(t, 4.5)))
    assert scene.caption.get_text() == "t = 4 s: remove 2"
    scene.update(int(np.searchsorted(t, 7.5)))
    assert "split into=2" in scene.caption.get_text()
    scene.update(int(np.searchsorted(t, 3.5)))
    assert scene.caption.get_text() == ""
    assert scene.cursor.get_width() == pytest.approx(3.5)


def test_trails_end_at_the_robots_and_span_the_trail(run2d):
    rp = load_replay(run2d)
    scene = anim.build_scene(rp, trail=2.0)
    k = 10
    scene.update(k)
    (path,) = scene.trails.get_paths()
    pts = scene.axes[0].transData.inverted().transform(path.vertices)
    per = pts.reshape(rp.ids.size, -1, 2)  # one polyline per robot, frames t-2 .. t
    assert per.shape[1] == 5  # 2 s of frames 0.5 s apart, both ends included
    alive = rp.alive[k]
    np.testing.assert_allclose(per[alive, -1, 0], rp.x[k, alive], atol=1e-9)
    np.testing.assert_allclose(per[alive, 0, 1], rp.y[k - 4, alive], atol=1e-9)
    assert np.isnan(per[~alive, -1]).all()  # a lost robot's trail stops where it was lost


def test_3d_runs_get_a_side_view_and_groups_get_colours(run3d):
    rp = load_replay(run3d)
    scene = anim.build_scene(rp)
    k = 6  # t = 3 s: robot 4 (ground) was lost at 2 s
    scene.update(k)
    assert len(scene.axes) == 2 and scene.axes[1].get_ylabel() == "z (ft)"
    live = rp.alive[k]
    side = np.stack([rp.x[k, live], rp.z[k, live]], 1)
    np.testing.assert_allclose(scene.side.get_offsets(), side)
    air, ground = scene.robots.get_paths()  # one compound path per group
    assert len(air.vertices) == 4 * 3 and len(ground.vertices) == 4 * 2
    fc = scene.robots.get_facecolors()
    assert len(fc) == 2 and not np.allclose(fc[0], fc[1])
    legend = [t.get_text() for t in scene.axes[0].get_legend().get_texts()]
    assert legend == ["air", "ground"]


def test_long_runs_are_subsampled_evenly_first_and_last_kept(tmp_path):
    d = write_run(tmp_path / "long", n=3, frames=101, dt=0.1)
    rp = load_replay(d, max_frames=11)
    np.testing.assert_allclose(rp.t, np.linspace(0.0, 10.0, 11), atol=1e-12)
    assert rp.recorded_frames == 101
    assert list(spread(10, 3)) == [0, 4, 9]  # 4.5 rounds to even
    assert list(spread(2, 5)) == [0, 1]


def test_gif_has_every_frame_and_loops(run2d, tmp_path):
    from PIL import Image

    out = anim.animate(run2d, tmp_path / "a.gif", fps=10, max_frames=15, dpi=50)
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 15
        assert im.info["loop"] == 0 and im.info["duration"] == 100
        assert im.size[0] % 16 == 0 and im.size[1] % 16 == 0
    assert not list(tmp_path.glob(".*.tmp"))


def test_mp4_is_h264_with_every_frame(run3d, tmp_path):
    import imageio_ffmpeg

    out = anim.animate(run3d, tmp_path / "a.mp4", fps=10, max_frames=12, dpi=50)
    assert out.read_bytes()[4:8] == b"ftyp"
    frames, secs = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == 12 and secs == pytest.approx(1.2, abs=0.11)


def test_a_failed_write_leaves_no_file(run2d, tmp_path, monkeypatch):
    def broken(scene, frames=None):
        yield np.zeros((64, 64, 3), np.uint8)
        raise RuntimeError("renderer died")

    monkeypatch.setattr(anim, "render", broken)
    with pytest.raises(RuntimeError, match="renderer died"):
        anim.animate(run2d, tmp_path / "x.gif")
    assert list(tmp_path.iterdir()) == []


def test_bad_arguments_name_the_argument(run2d, tmp_path):
    with pytest.raises(ValueError, match="format 'avi'"):
        anim.animate(run2d, tmp_path / "x.avi", fmt="avi")
    with pytest.raises(ValueError, match="fps 0"):
        anim.animate(run2d, tmp_path / "x.gif", fps=0)


def test_gif_frames_decode_to_the_rendered_frames_in_its_palette(run2d, tmp_path):
    """Each stored frame keeps only the changed pixels; decoded (over the frames before it),
    it is exactly the rendered frame in the GIF's palette."""
    from PIL import Image

    rp = load_replay(run2d, max_frames=6)
    rendered = list(anim.render(anim.build_scene(rp, dpi=40)))
    palette = anim.gif_palette([rendered[0], rendered[3], rendered[5]])
    out = anim.animate(run2d, tmp_path / "a.gif", max_frames=6, dpi=40)
    with Image.open(out) as im:
        for k in range(6):
            im.seek(k)
            want = Image.fromarray(rendered[k]).quantize(palette=palette, dither=0)
            np.testing.assert_array_equal(
                np.asarray(im.convert("RGB")), np.asarray(want.convert("RGB"))
            )
            assert np.abs(np.asarray(want.convert("RGB")).astype(int) - rendered[k]).mean() < 4
