"""The recorder: observes the run from outside and streams frames to Parquet chunks.

Layout under the run directory::

    trajectory/part-000000.parquet …   one row per robot per recorded instant
    reference/part-000000.parquet …    one row per recorded instant (the formation centre)
    manifest.json                      committed chunks with their SHA-256, the last checkpoint

A chunk is written aside and renamed into place when complete (:mod:`swarmfield.record.atomic`);
the manifest is rewritten atomically after each chunk, so after a crash at any moment every
chunk named in the manifest is complete and matches its checksum. Memory is bounded by one
chunk (``chunk_frames`` frames or ``chunk_rows`` rows, whichever comes first).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from swarmfield.record.atomic import atomic_write, atomic_write_json, sha256_file

FORMAT = "swarmfield-run/1"
MANIFEST = "manifest.json"

TRAJECTORY_SCHEMA = pa.schema(
    [
        pa.field("t", pa.float64(), metadata={"unit": "s"}),
        pa.field("robot", pa.int64()),
        pa.field("x", pa.float64(), metadata={"unit": "ft"}),
        pa.field("y", pa.float64(), metadata={"unit": "ft"}),
        pa.field("heading", pa.float64(), metadata={"unit": "rad"}),
        pa.field("speed", pa.float64(), metadata={"unit": "ft/s"}),
        pa.field("alive", pa.bool_()),
        pa.field("nearest", pa.float64(), metadata={"unit": "ft"}),
        pa.field("clearance", pa.float64(), metadata={"unit": "ft"}),
    ]
)

REFERENCE_SCHEMA = pa.schema(
    [
        pa.field("t", pa.float64(), metadata={"unit": "s"}),
        pa.field("center_x", pa.float64(), metadata={"unit": "ft"}),
        pa.field("center_y", pa.float64(), metadata={"unit": "ft"}),
        pa.field("heading", pa.float64(), metadata={"unit": "rad"}),
        pa.field("attract_x", pa.float64(), metadata={"unit": "ft"}),
        pa.field("attract_y", pa.float64(), metadata={"unit": "ft"}),
        pa.field("avoid_distance", pa.float64(), metadata={"unit": "ft"}),
        pa.field("alive_count", pa.int64()),
    ]
)


def read_manifest(run_dir: str | Path) -> dict[str, Any] | None:
    """The run's manifest, or None when there is none."""
    p = Path(run_dir) / MANIFEST
    if not p.is_file():
        return None
    return json.loads(p.read_text(encoding="utf-8"))


def new_manifest() -> dict[str, Any]:
    """An empty manifest."""
    return {
        "format": FORMAT,
        "complete": False,
        "frames": 0,
        "last_step": None,
        "datasets": {"trajectory": [], "reference": []},
        "checkpoint": None,
    }


class Recorder:
    """Buffers frames and commits them in chunks.

    Parameters
    ----------
    run_dir : the run directory (must exist).
    chunk_frames, chunk_rows : commit a chunk when either is reached.
    checkpoint : called as ``checkpoint(step)`` after each chunk's data is on disk and before
        the manifest names it; returns the checkpoint's file name (relative to ``run_dir``).
    manifest : an existing manifest to continue (resume); chunks it names are kept.
    """

    def __init__(
        self,
        run_dir: str | Path,
        *,
        chunk_frames: int = 100,
        chunk_rows: int = 2_000_000,
        checkpoint: Callable[[int], str | None] | None = None,
        manifest: dict[str, Any] | None = None,
    ) -> None:
        self.run_dir = Path(run_dir)
        self.chunk_frames = chunk_frames
        self.chunk_rows = chunk_rows
        self._checkpoint = checkpoint
        self.manifest = manifest if manifest is not None else new_manifest()
        for name in ("trajectory", "reference"):
            (self.run_dir / name).mkdir(parents=True, exist_ok=True)
        self._traj: list[dict[str, np.ndarray]] = []
        self._ref: list[dict[str, Any]] = []
        self._rows = 0
        self._last_step: int | None = None

    @property
    def buffered_frames(self) -> int:
        """Frames recorded but not yet committed."""
        return len(self._ref)

    def frame(
        self,
        *,
        step: int,
        t: float,
        ids: np.ndarray,
        alive: np.ndarray,
        x: np.ndarray,
        nearest: np.ndarray,
        clearance: np.ndarray,
        center: np.ndarray,
        heading: float,
        attract: np.ndarray | None,
        avoid_distance: float,
    ) -> None:
        """Record one instant (copies what it keeps). Commits a chunk when one is full."""
        n = ids.shape[0]
        self._traj.append(
            {
                "t": np.full(n, t),
                "robot": ids.astype(np.int64, copy=True),
                "x": x[:, 0].copy(),
                "y": x[:, 1].copy(),
                "heading": x[:, 2].copy(),
                "speed": x[:, 3].copy(),
                "alive": alive.copy(),
                "nearest": nearest.astype(np.float64, copy=True),
                "clearance": clearance.astype(np.float64, copy=True),
            }
        )
        ax, ay = (np.nan, np.nan) if attract is None else (float(attract[0]), float(attract[1]))
        self._ref.append(
            {
                "t": t,
                "center_x": float(center[0]),
                "center_y": float(center[1]),
                "heading": float(heading),
                "attract_x": ax,
                "attract_y": ay,
                "avoid_distance": float(avoid_distance),
                "alive_count": int(alive.sum()),
            }
        )
        self._rows += n
        self._last_step = step
        if len(self._ref) >= self.chunk_frames or self._rows >= self.chunk_rows:
            self.flush()

    def flush(self) -> None:
        """Commit the buffered frames as one chunk (no-op when empty)."""
        if not self._ref:
            return
        index = len(self.manifest["datasets"]["trajectory"])
        name = f"part-{index:06d}.parquet"
        traj = pa.Table.from_pydict(
            {k: np.concatenate([f[k] for f in self._traj]) for k in TRAJECTORY_SCHEMA.names},
            schema=TRAJECTORY_SCHEMA,
        )
        ref = pa.Table.from_pylist(self._ref, schema=REFERENCE_SCHEMA)
        entries = {}
        for dataset, table in (("trajectory", traj), ("reference", ref)):
            path = self.run_dir / dataset / name
            atomic_write(path, lambda p, tb=table: pq.write_table(tb, p, compression="zstd"))
            entries[dataset] = {
                "file": f"{dataset}/{name}",
                "sha256": sha256_file(path),
                "rows": table.num_rows,
                "t_first": float(self._ref[0]["t"]),
                "t_last": float(self._ref[-1]["t"]),
            }
        step = int(self._last_step) if self._last_step is not None else 0
        checkpoint = self._checkpoint(step) if self._checkpoint else None
        m = self.manifest
        for dataset, entry in entries.items():
            m["datasets"][dataset].append(entry)
        m["frames"] += len(self._ref)
        m["last_step"] = step
        if checkpoint is not None:
            m["checkpoint"] = {"file": checkpoint, "step": step}
        atomic_write_json(self.run_dir / MANIFEST, m)
        self._traj.clear()
        self._ref.clear()
        self._rows = 0

    def close(self, *, complete: bool) -> None:
        """Commit what is buffered and mark the run complete (or not)."""
        self.flush()
        self.manifest["complete"] = bool(complete)
        atomic_write_json(self.run_dir / MANIFEST, self.manifest)


def verify(run_dir: str | Path) -> list[str]:
    """Check every chunk named in the manifest against its checksum; return problems found."""
    m = read_manifest(run_dir)
    if m is None:
        return ["no manifest.json"]
    problems = []
    for entries in m["datasets"].values():
        for e in entries:
            p = Path(run_dir) / e["file"]
            if not p.is_file():
                problems.append(f"{e['file']}: missing")
            elif sha256_file(p) != e["sha256"]:
                problems.append(f"{e['file']}: checksum mismatch")
    return problems
