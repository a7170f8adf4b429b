"""Helpers shared by the tests: reference runs, recordings built by hand, interrupting and
killing runs at known points, exact minimum separations.

Import them as ``from helpers import …`` (``tests/conftest.py`` puts this folder on the path).
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
from scipy.spatial.distance import pdist

from swarmfield.record.recorder import Recorder, content_hash, read_committed, read_manifest
from swarmfield.run import run

# -- exact geometry ---------------------------------------------------------------------------


def min_separation(xy: np.ndarray) -> float:
    """Least distance (ft) between two of the points ``xy`` (n, 2), all pairs; inf for n < 2."""
    p = np.asarray(xy, dtype=np.float64)
    return float(pdist(p).min()) if p.shape[0] >= 2 else float("inf")


def ring(n: int, r: float = 10.0, phase: float = 0.3, center=(0.0, 0.0)) -> np.ndarray:
    """``n`` points evenly on a circle of radius ``r`` ft (n, 2)."""
    th = phase + 2 * np.pi * np.arange(n) / n
    return np.asarray(center) + np.stack([r * np.cos(th), r * np.sin(th)], axis=1)


def ellipse_points(a: float, b: float, n: int, angle: float = 0.0, center=(0.0, 0.0)):
    """``n`` points evenly in the parameter angle of an ellipse with semi-axes a (x), b (y),
    turned by ``angle`` rad about ``center``."""
    s = 2 * np.pi * np.arange(n) / n + 0.3
    p = np.stack([a * np.cos(s), b * np.sin(s)], axis=1)
    c, sn = np.cos(angle), np.sin(angle)
    return p @ np.array([[c, -sn], [sn, c]]).T + np.asarray(center)


# -- recordings built by hand -------------------------------------------------------------------


def recording(
    frames: Iterable[tuple[float, np.ndarray]],
    *,
    center: Callable[[float], Sequence[float]] = lambda t: (0.0, 0.0),
    heading: Callable[[float], float] = lambda t: 0.0,
    alive: Callable[[float, int], bool] = lambda t, i: True,
    speed: float = 1.0,
    nearest: float | None = None,
    groups: Sequence[str] | None = None,
    avoid_distance: float | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(trajectory, reference) DataFrames in the layout of a run directory from
    (t, positions (n, 2) or (n, 3)) frames; robot ids are the row indices. 3D positions add
    ``z`` (and ``center_z`` from a 3-coordinate ``center``); ``groups`` names each robot's
    group (the ``group`` column). ``nearest`` None stores null (no neighbour within the
    cut-off); ``clearance`` is always null (no obstacle)."""
    rows, refs = [], []
    for t, xy in frames:
        for i, p in enumerate(np.asarray(xy, dtype=np.float64)):
            row = {
                "t": t,
                "robot": i,
                "x": p[0],
                "y": p[1],
                "heading": 0.0,
                "speed": speed,
                "alive": bool(alive(t, i)),
                "nearest": np.nan if nearest is None else nearest,
                "clearance": np.nan,
            }
            if p.size == 3:
                row["z"] = p[2]
            if groups is not None:
                row["group"] = groups[i]
            rows.append(row)
        c = tuple(center(t))
        ref = {"t": t, "center_x": c[0], "center_y": c[1], "heading": heading(t)}
        if len(c) == 3:
            ref["center_z"] = c[2]
        if avoid_distance is not None:
            ref["avoid_distance"] = avoid_distance
        refs.append(ref)
    return pd.DataFrame(rows), pd.DataFrame(refs)


def on_tilted_ring(
    n: int, r: float, normal: Sequence[float], phase: float = 0.3, center=(0.0, 0.0, 0.0)
) -> np.ndarray:
    """``n`` points (n, 3) evenly on a circle of radius ``r`` ft in the plane through
    ``center`` with unit normal ∥ ``normal`` (along that plane's e1, e2 of
    :func:`swarmfield.fields.formation.plane_basis`)."""
    from swarmfield.fields.formation import plane_basis

    e1, e2, _ = plane_basis(normal)
    th = phase + 2 * np.pi * np.arange(n) / n
    return np.asarray(center) + np.outer(r * np.cos(th), e1) + np.outer(r * np.sin(th), e2)


def octahedron(r: float, center=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The 6 vertices (6, 3) of a regular octahedron on a sphere of radius ``r`` ft: every
    vertex's nearest neighbour is r·√2 away."""
    return np.asarray(center) + r * np.vstack([np.eye(3), -np.eye(3)])


# -- reference runs -------------------------------------------------------------------------------


class ReferenceRun:
    """An uninterrupted run of a scenario (TOML text), in this process, with what the crash
    and resume tests compare against: the trajectory table sorted by (t, robot), its frame
    times, the content hashes of the three datasets and the chunk checksums."""

    def __init__(self, root: Path, text: str, name: str = "scenario.toml") -> None:
        root.mkdir(parents=True, exist_ok=True)
        self.scenario = root / name
        self.scenario.write_text(text)
        self.dir = root / "reference"
        run(self.scenario, self.dir, plots=False)
        self.table = read_committed(self.dir).sort_by([("t", "ascending"), ("robot", "ascending")])
        self.times = np.unique(self.table.column("t").to_numpy())
        self.hash = content_hash(self.dir)
        self.ref_hash = content_hash(self.dir, "reference")
        self.groups_hash = content_hash(self.dir, "groups")
        self.chunks = chunk_hashes(self.dir)

    def assert_same(self, out: Path, *, same_chunks: bool) -> None:
        """``out`` holds a complete run, bitwise this one's (the same chunk files too when
        ``same_chunks``: the chunk boundaries did not move)."""
        from swarmfield.record.recorder import verify

        assert read_manifest(out)["complete"] is True
        assert verify(out) == []
        assert content_hash(out) == self.hash
        assert content_hash(out, "reference") == self.ref_hash
        assert content_hash(out, "groups") == self.groups_hash
        if same_chunks:
            assert chunk_hashes(out) == self.chunks


def chunk_hashes(out: Path) -> list[str]:
    """SHA-256 of every chunk the manifest names, in order."""
    m = read_manifest(out)
    return [e["sha256"] for entries in m["datasets"].values() for e in entries]


def bits(col: pa.ChunkedArray) -> np.ndarray:
    """A column's values as comparable bits (floats as their 64-bit patterns, nulls as NaN)."""
    a = np.asarray(col.to_numpy())
    return a.view(np.uint64) if a.dtype == np.float64 else a


def tree_state(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` with its bytes (to check that nothing changed)."""
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


# -- interrupting a run at a known step ---------------------------------------------------------


class SigintAt:
    """Monkeypatch ``swarmfield.run.Recorder`` with this: a Recorder that sends this process
    SIGINT right after it records the frame at one of ``steps`` (deterministic, any speed)."""

    def __init__(self, steps: Iterable[int]) -> None:
        self.steps = set(steps)

    def __call__(self, *args: Any, **kwargs: Any) -> Recorder:
        steps = self.steps

        class Interrupting(Recorder):
            def frame(self, *, step: int, **kw: Any) -> None:
                super().frame(step=step, **kw)
                if step in steps:
                    os.kill(os.getpid(), signal.SIGINT)

        return Interrupting(*args, **kwargs)


def interrupt_and_resume(monkeypatch: Any, scenario: Any, out: Path, steps: Iterable[int]):
    """Run ``scenario`` into ``out``, interrupted by SIGINT right after the frame of each of
    ``steps`` (:class:`SigintAt`), and resume it after every interruption until it is
    complete. Returns the first interruption (:class:`~swarmfield.run.RunInterrupted`)."""
    import pytest

    from swarmfield import run as run_module
    from swarmfield.run import RunInterrupted

    steps = set(steps)
    monkeypatch.setattr(run_module, "Recorder", SigintAt(steps))
    with pytest.raises(RunInterrupted) as info:
        run(scenario, out, plots=False)
    for _ in range(len(steps)):  # interrupted again while resuming, then resumed to the end
        try:
            run(out=out, resume=True, plots=False)
            break
        except RunInterrupted:
            pass
    monkeypatch.undo()
    if not read_manifest(out)["complete"]:
        run(out=out, resume=True, plots=False)
    return info.value


# -- a child run that waits at each commit ------------------------------------------------------

#: Runs ``swarmfield run ARGS``; after every rename of manifest.json (a commit point) it writes
#: one byte to stdout and waits for one byte on stdin (EOF: it runs on freely).
_GATED = textwrap.dedent(
    """
    import os, sys
    real = os.replace
    def replace(src, dst):
        real(src, dst)
        if str(dst).endswith("manifest.json"):
            os.write(1, b"\\x01")
            os.read(0, 1)
    os.replace = replace
    from swarmfield.cli import main
    sys.argv = ["swarmfield", "run", *sys.argv[1:]]
    main()
    """
)


class GatedRun:
    """``swarmfield run`` in a child process that stops after each commit until told to go.

    The parent decides when the child runs, so a kill or a signal lands where the test wants
    it whatever the machine's speed: after :meth:`advance_to` the child is stopped right
    after committing ``frames`` frames (it cannot have finished), and :meth:`step` lets it
    compute and commit one more chunk (or be killed while doing so).
    """

    def __init__(self, args: Sequence[str], cwd: Path, timeout: float = 120.0) -> None:
        self.timeout = timeout
        self.stderr = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _GATED, *args],
            cwd=cwd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.stderr,
        )
        self.out = Path(cwd, args[args.index("--out") + 1])
        self.wait_commit()  # the manifest written at the start

    def _error(self) -> str:
        self.stderr.seek(0)
        return self.stderr.read().decode(errors="replace")

    def wait_commit(self) -> None:
        """Block until the child reports its next commit (it then waits)."""
        fd = self.proc.stdout.fileno()
        end = time.monotonic() + self.timeout
        while True:
            ready, _, _ = select.select([fd], [], [], max(0.0, end - time.monotonic()))
            if not ready:
                raise AssertionError(f"no commit within {self.timeout} s")
            byte = os.read(fd, 1)
            if byte == b"\x01":
                return
            if byte == b"":
                rc = self.proc.wait()
                raise AssertionError(f"the run ended (rc {rc}) before the commit: {self._error()}")

    def go(self) -> None:
        """Let the child continue past the commit it waits at."""
        self.proc.stdin.write(b"g")
        self.proc.stdin.flush()

    def step(self) -> None:
        """One more commit: go, and wait until it is done."""
        self.go()
        self.wait_commit()

    def frames(self) -> int:
        return int(read_manifest(self.out)["frames"])

    def advance_to(self, frames: int) -> None:
        """Step until at least ``frames`` frames are committed."""
        while self.frames() < frames:
            self.step()

    def release(self) -> None:
        """Let the child run freely to its end (stdin closed)."""
        self.proc.stdin.close()

    def finish(self, timeout: float = 120.0) -> tuple[int, str]:
        """(exit status, stderr) once the child has ended."""
        if not self.proc.stdin.closed:
            self.release()
        self.proc.stdout.read()  # drain (a full pipe would block the child) until it exits
        rc = self.proc.wait(timeout=timeout)
        return rc, self._error()
