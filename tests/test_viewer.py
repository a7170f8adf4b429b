"""The viewer page: self-contained, decimated to its limits, and working in a real browser.

The browser tests drive the system's Chromium (Debian package ``chromium``, which ``.ci/run``
installs) through playwright, headless, with an empty profile and every request that is not
``file:`` aborted (and recorded, so a page that tries to reach the network fails).
"""

from __future__ import annotations

import re
import shutil

import numpy as np
import pytest
from synthetic_runs import recorded, write_run

from swarmfield.viewer import payload as pl
from swarmfield.viewer import viewer_html, write_viewer
from swarmfield.viz.replay import spread

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
GROUPS = ["air", "air", "ground", "ground", "ground", "air"]


@pytest.fixture(scope="module")
def run2d(tmp_path_factory):
    events = [{"at": 4.0, "remove": [2]}, {"at": 7.0, "scatter": {"radius": 3.0}}]
    return write_run(tmp_path_factory.mktemp("v2"), n=6, lost={2: 4.0}, events=events)


@pytest.fixture(scope="module")
def run3d(tmp_path_factory):
    return write_run(tmp_path_factory.mktemp("v3"), n=6, dim=3, groups=GROUPS)


# -- the file ------------------------------------------------------------------------------


def test_page_is_self_contained(run2d):
    page = viewer_html(run2d)
    assert "<script src" not in page and '<link rel="stylesheet"' not in page
    assert not re.search(r"(src|href)=\"(https?:)?//", page)
    assert "http://" not in page and "https://" not in page
    assert page.count("<script") == 2  # the data and the code, both inline


def test_names_cannot_break_out_of_the_page(tmp_path):
    d = write_run(tmp_path / "x", name="</script><b>x</b>", frames=3)
    page = viewer_html(d)
    assert page.count("</script>") == 2  # only the page's own two
    assert "<title>&lt;/script&gt;&lt;b&gt;x&lt;/b&gt; — swarmfield</title>" in page


def test_write_viewer_default_path_and_atomic(run2d, tmp_path):
    d = tmp_path / "copy"
    shutil.copytree(run2d, d)
    path = write_viewer(d)
    assert path == d / "viewer.html" and path.read_text().startswith("<!doctype html>")
    assert not list(d.glob(".*.tmp"))


@pytest.mark.parametrize(
    ("frames", "robots", "want"),
    [
        (551, 10, (551, 10)),  # a paper run: every frame
        (6001, 10, (1000, 10)),  # a long run: MAX_FRAMES
        (201, 10_000, (60, 10_000)),  # 10^4 robots: fewer frames, all robots
        (201, 100_000, (60, 10_000)),  # 10^5: MIN_FRAMES of a subset of the robots
        (20, 100_000, (20, 30_000)),
    ],
)
def test_budget_keeps_to_the_stated_limits(frames, robots, want):
    keep = pl.budget(frames, robots)
    assert keep == want
    assert keep[0] * keep[1] <= pl.MAX_SAMPLES


def test_large_runs_are_decimated_to_the_budget(tmp_path, monkeypatch):
    d = write_run(tmp_path / "big", n=40, frames=50, dt=0.2)
    monkeypatch.setattr(pl, "MAX_SAMPLES", 400)
    monkeypatch.setattr(pl, "MIN_FRAMES", 20)
    data = pl.build_payload(d)
    assert (data["frames"], data["robots"]) == (20, 20)
    assert data["total_robots"] == 40 and data["recorded_frames"] == 50
    assert data["t"][0] == 0.0 and data["t"][-1] == pytest.approx(9.8)
    assert data["ids"] == spread(40, 20).tolist()  # evenly over the ids, first and last


def test_payload_holds_the_recorded_positions(run3d):
    data = pl.build_payload(run3d)
    rec = recorded(run3d)
    import base64

    x = np.frombuffer(base64.b64decode(data["arrays"]["x"]), "<f4").reshape(data["frames"], -1)
    z = np.frombuffer(base64.b64decode(data["arrays"]["z"]), "<f4").reshape(x.shape)
    np.testing.assert_allclose(x.ravel(), rec["x"], rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(z.ravel(), rec["z"], rtol=1e-6, atol=1e-5)
    assert data["groups"] == ["air", "ground"] and data["group_of"] == [0, 0, 1, 1, 1, 0]
    assert data["is3d"] and data["extent"]["z1"] > data["extent"]["z0"]


# -- in the browser --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    from pathlib import Path

    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} not found: `apt-get install -y chromium` (.ci/run does)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("profile")),
            executable_path=CHROMIUM,
            headless=True,
            args=ARGS,
            viewport={"width": 1000, "height": 800},
        )
        ctx.requests = []  # type: ignore[attr-defined]

        def route(r):
            if r.request.url.startswith("file:"):
                r.continue_()
            else:
                ctx.requests.append(r.request.url)  # type: ignore[attr-defined]
                r.abort()

        ctx.route("**/*", route)
        yield ctx
        ctx.close()


def open_page(browser, path):
    page = browser.new_page()
    problems = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.goto(path.resolve().as_uri())
    page.wait_for_function("window.swarmfield !== undefined")
    return page, problems


def near_recorded(frame, rows, cols=("x", "y")):
    got = np.array(sorted(frame))
    want = rows.sort_values("robot")[["robot", *cols]].to_numpy()
    np.testing.assert_array_equal(got[:, 0], want[:, 0])
    np.testing.assert_allclose(got[:, 1:], want[:, 1:], rtol=1e-6, atol=1e-5)


def test_browser_draws_plays_and_seeks(browser, run2d, tmp_path):
    html = write_viewer(run2d, tmp_path / "v.html")
    page, problems = open_page(browser, html)
    sf = "window.swarmfield"
    rec = recorded(run2d)
    # drawn at t = 0: every robot, at its recorded position, and pixels on the canvas
    assert page.evaluate(f"{sf}.time()") == 0.0
    near_recorded(page.evaluate(f"{sf}.frame()"), rec[rec["t"] == 0.0])
    inked = page.evaluate(
        """() => { const c = document.getElementById('sf-top'), g = c.getContext('2d');
        const d = g.getImageData(0, 0, c.width, c.height).data; let n = 0;
        for (let i = 0; i < d.length; i += 4) if (d[i + 3] > 0) n++; return n; }"""
    )
    assert inked > 500
    # playing advances the clock and moves the robots; pausing stops both
    page.evaluate(f"{sf}.setSpeed(4); {sf}.play()")
    page.wait_for_function(f"{sf}.time() > 1.0", timeout=5000)
    page.evaluate(f"{sf}.pause()")
    t_paused = page.evaluate(f"{sf}.time()")
    moved = np.array(sorted(page.evaluate(f"{sf}.frame()")))
    start = np.array(sorted(page.evaluate(f"{sf}.seek(0); {sf}.frame()")))
    assert np.abs(moved[:, 1:] - start[:, 1:]).max() > 0.5
    page.wait_for_timeout(150)
    assert page.evaluate(f"{sf}.time()") == 0.0 and not page.evaluate(f"{sf}.playing()")
    assert 1.0 < t_paused < 10.0
    # seeking lands on the recorded positions (lost robots included, where they were lost)
    for t in (2.5, 4.0, 6.5, 10.0):
        page.evaluate(f"{sf}.seek({t})")
        assert page.evaluate(f"{sf}.time()") == t
        near_recorded(page.evaluate(f"{sf}.frame()"), rec[rec["t"] == t])
    assert "t = 10.00 / 10.0 s" in page.inner_text("#sf-clock")
    # between frames: on the segment between the two recorded positions
    page.evaluate(f"{sf}.seek(1.25)")
    mid = np.array(sorted(page.evaluate(f"{sf}.frame()")))[:, 1:]
    a = rec[rec["t"] == 1.0].sort_values("robot")[["x", "y"]].to_numpy()
    b = rec[rec["t"] == 1.5].sort_values("robot")[["x", "y"]].to_numpy()
    np.testing.assert_allclose(mid, (a + b) / 2, atol=1e-4)
    # the events sit on the slider; the chart has its series
    assert page.locator("#sf-events span").count() == 2
    assert page.locator("#sf-events span").first.get_attribute("title") == "t = 4 s: remove 2"
    page.close()
    assert problems == [] and browser.requests == []


def test_browser_3d_and_groups_hover_and_select(browser, run3d, tmp_path):
    html = write_viewer(run3d, tmp_path / "v3.html")
    page, problems = open_page(browser, html)
    sf = "window.swarmfield"
    rec = recorded(run3d)
    page.evaluate(f"{sf}.seek(3)")
    near_recorded(page.evaluate(f"{sf}.frame()"), rec[rec["t"] == 3.0], ("x", "y", "z"))
    assert page.is_visible("#sf-side")
    where = page.evaluate(f"{sf}.locate(3)")
    page.mouse.move(where["x"], where["y"])
    tip = page.inner_text("#sf-tip")
    assert "robot 3" in tip and "group ground" in tip and "ft/s" in tip
    page.evaluate(f"{sf}.select(0)")
    assert "robot 0 group air" in page.inner_text("#sf-selected")
    page.evaluate(f"{sf}.seek(6)")
    row = rec[(rec["t"] == 6.0) & (rec["robot"] == 0)].iloc[0]
    assert f"({row['x']:.2f}, {row['y']:.2f}, {row['z']:.2f}) ft" in page.inner_text("#sf-selected")
    page.close()
    assert problems == [] and browser.requests == []


def test_notebook_view_embeds_the_page_and_runs_in_its_iframe(browser, run2d):
    import html as htmlmod

    from swarmfield.viewer.notebook import view

    frame = view(run2d, height=600)
    tag = frame._repr_html_()
    assert tag.startswith("<iframe srcdoc=") and "height: 600px" in tag
    src = re.search(r'srcdoc="([^"]*)"', tag).group(1)
    assert htmlmod.unescape(src) == frame.html == viewer_html(run2d)
    page = browser.new_page()
    problems = []
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.set_content(f"<!doctype html><body>{tag}</body>")
    inner = page.frames[1]
    inner.wait_for_function("window.swarmfield !== undefined")
    assert inner.evaluate("window.swarmfield.seek(4); window.swarmfield.time()") == 4.0
    assert len(inner.evaluate("window.swarmfield.frame()")) == 6
    page.close()
    assert problems == [] and browser.requests == []
