"""An interactive replay of a run in one self-contained HTML file.

The page (``swarmfield view DIR``) holds its JavaScript, its style and the run's data inline:
it needs no network and works opened from ``file://``. It draws the robots with their heading
(coloured by group), trails, the obstacles, the formation centre and its track, the band, the
attractive point and lost robots; it has play/pause, a time slider with the events marked on
it, a speed control, trails on/off, the robot under the pointer (click to follow one), a top
and a side view for 3D runs, and the main metrics over time under the view (click to seek).

Large runs are decimated so the page stays small: see :mod:`swarmfield.viewer.payload`
(at most 1000 frames and 6 × 10⁵ robot-frames, ≈ 10 MB).

Scripting (and the browser tests) use ``window.swarmfield``: ``play()``, ``pause()``,
``seek(t)`` (s), ``time()`` (the simulated time shown, s), ``frame()`` (the robots drawn now,
``[[id, x, y], …]`` in ft, ``[[id, x, y, z], …]`` in 3D), ``playing()``, ``setSpeed(x)``
(× real time), ``select(id)``, ``locate(id)`` (where the robot is drawn, in client pixels)
and ``times()`` (the frames the page holds, s). Between two recorded frames positions are
interpolated linearly; at a frame's time they are the recorded ones. ``viewer.html#t=30``
opens the page at t = 30 s.
"""

from __future__ import annotations

import html
import json
import re
from importlib import resources
from pathlib import Path

from swarmfield.viewer.payload import MAX_FRAMES, MAX_SAMPLES, MIN_FRAMES, build_payload

__all__ = ["MAX_FRAMES", "MAX_SAMPLES", "MIN_FRAMES", "viewer_html", "write_viewer"]


def _asset(name: str) -> str:
    return resources.files("swarmfield.viewer").joinpath(name).read_text(encoding="utf-8")


def _json_for_script(obj: object) -> str:
    """JSON that is safe inside a <script> element (no ``</script>``, no ``<!--``)."""
    text = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def viewer_html(run_dir: str | Path) -> str:
    """The viewer page of the run in ``run_dir``, as one HTML string (see the module doc)."""
    data = build_payload(run_dir)
    parts = {
        "title": html.escape(f"{data['name']} — swarmfield"),
        "css": _asset("viewer.css"),
        "js": _asset("viewer.js"),
        "data": _json_for_script(data),
    }
    template = _asset("template.html")
    return re.sub(r"\{\{(title|css|js|data)\}\}", lambda m: parts[m.group(1)], template)


def write_viewer(run_dir: str | Path, out: str | Path | None = None) -> Path:
    """Write the viewer page of the run in ``run_dir`` to ``out`` (default
    ``run_dir/viewer.html``), atomically, and return its path."""
    from swarmfield.record.atomic import atomic_write_text

    target = Path(out) if out is not None else Path(run_dir) / "viewer.html"
    atomic_write_text(target, viewer_html(run_dir))
    return target
