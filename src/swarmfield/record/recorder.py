"""The recorder: observes the run from outside and streams frames to Parquet chunks.

Layout under the run directory::

    trajectory/part-000000.parquet …   one row per robot per recorded instant
    reference/part-000000.parquet …    one row per recorded instant (the formation centre)
    manifest.json                      committed chunks with their SHA-256, the last checkpoint

A chunk is written aside and renamed into place when complete (:mod:`swarmfield.record.atomic`);
the manifest is rewritten atomically after each chunk, so after a crash at any moment every
chunk named in the manifest is complete and matches its checksum. Memory is bounded by one
chunk (``chunk_frames`` frames or ``chunk_rows`` rows, whichever comes first).

Commit order of a chunk: trajectory file, reference file, checkpoint, manifest (the commit
point), then the previous checkpoint is removed. A crash before the manifest is rewritten can
leave one complete, correct chunk that the manifest does not name yet; ``run --resume``
deletes it and writes it again. :func:`committed_files` and :func:`content_hash` read only
what the manifest names.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from swarmfield.record import checkpoint as ckpt
from swarmfield.record.atomic import (
    atomic_write_bytes,
    atomic_write_json,
    sha256_bytes,
    sha256_file,
)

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
        # null: no live neighbour within the avoidance cut-off (or avoidance off, or lost)
        pa.field("nearest", pa.float64(), metadata={"unit": "ft"}),
        # null: no obstacle in the scenario (or the robot is lost)
        pa.field("clearance", pa.float64(), metadata={"unit": "ft"}),
    ]
)
#: Trajectory columns whose "none" (inf from the engine) is stored as null.
NULLABLE = ("nearest", "clearance")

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
        # The formation in force at that instant (after any ``set`` event):
        pa.field("ring_radius", pa.float64(), metadata={"unit": "ft"}),  # r*, 0: no band
        pa.field("d_c", pa.float64(), metadata={"unit": "ft"}),
        pa.field("band_x", pa.float64(), metadata={"unit": "ft"}),  # semi-axis, frame x
        pa.field("band_y", pa.float64(), metadata={"unit": "ft"}),  # semi-axis, frame y
    ]
)


class ManifestError(ValueError):
    """A manifest.json that is not a swarmfield run's (unreadable or of another format)."""


def read_manifest(run_dir: str | Path) -> dict[str, Any] | None:
    """The run's manifest, or None when there is none. Raises :class:`ManifestError` for a
    file that is not a swarmfield manifest."""
    p = Path(run_dir) / MANIFEST
    if not p.is_file():
        return None
    try:
        m = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ManifestError(f"{p}: not a readable manifest ({exc.__class__.__name__})") from None
    if not isinstance(m, dict) or not str(m.get("format", "")).startswith("swarmfield-run/"):
        raise ManifestError(f"{p}: not a swarmfield run manifest")
    _check_names(p, m)
    return m


_CHUNK_NAME = re.compile(r"^(trajectory|reference)/part-[0-9]{6,}\.parquet$")
_CHECKPOINT_NAME = re.compile(r"^checkpoint/step-[0-9]{12,}\.npz$")


def _check_names(p: Path, m: dict[str, Any]) -> None:
    """Every file a manifest names is one of ours, inside the run directory (a manifest
    edited to name ``../elsewhere`` is refused rather than read, written or deleted)."""
    try:
        datasets = m["datasets"]
        files = [(str(e["file"]), ds_name) for ds_name in datasets for e in datasets[ds_name]]
        ck = m.get("checkpoint")
        ck_file = None if ck is None else str(ck["file"])
    except (KeyError, TypeError):
        raise ManifestError(f"{p}: not a swarmfield run manifest (malformed)") from None
    for name, ds_name in files:
        if not _CHUNK_NAME.match(name) or not name.startswith(f"{ds_name}/"):
            raise ManifestError(f"{p}: names {name!r}, not a chunk of this run")
    if ck_file is not None and not _CHECKPOINT_NAME.match(ck_file):
        raise ManifestError(f"{p}: names checkpoint {ck_file!r}, not one of this run")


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


def _parquet_bytes(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return sink.getvalue().to_pybytes()


class Recorder:
    """Buffers frames and commits them in chunks.

    Parameters
    ----------
    run_dir : the run directory (must exist).
    chunk_frames, chunk_rows : commit a chunk when either is reached.
    checkpoint : called after each chunk's data is on disk and before the manifest names it;
        writes a checkpoint and returns its manifest entry (``file``, ``step``, ``sha256``).
    manifest : an existing manifest to continue (resume); chunks it names are kept.
    """

    def __init__(
        self,
        run_dir: str | Path,
        *,
        chunk_frames: int = 100,
        chunk_rows: int = 2_000_000,
        checkpoint: Callable[[], dict[str, Any]] | None = None,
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
        last = self.manifest.get("last_step")
        self._last_step: int | None = None if last is None else int(last)

    @property
    def buffered_frames(self) -> int:
        """Frames recorded but not yet committed."""
        return len(self._ref)

    @property
    def last_step(self) -> int | None:
        """Step of the last frame recorded (committed or buffered), None before the first."""
        return self._last_step

    def wants(self, step: int) -> bool:
        """True when a frame at ``step`` is new (after every frame recorded so far)."""
        return self._last_step is None or step > self._last_step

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
        band: tuple[float, float, float, float] | None = None,
    ) -> None:
        """Record one instant (copies what it keeps). Commits a chunk when one is full.

        ``band`` is the formation in force: (ring_radius, d_c, band_x, band_y) ft (see
        :func:`swarmfield.metrics.band_axes`); NaN when not given. ``nearest`` and
        ``clearance`` are stored as null where they are not finite (no neighbour within the
        cut-off, no obstacle)."""
        if not self.wants(step):
            raise ValueError(f"frame at step {step} is not after step {self._last_step}")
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
        ring, d_c, bx, by = (np.nan,) * 4 if band is None else (float(v) for v in band)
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
                "ring_radius": ring,
                "d_c": d_c,
                "band_x": bx,
                "band_y": by,
            }
        )
        self._rows += n
        self._last_step = step
        if len(self._ref) >= self.chunk_frames or self._rows >= self.chunk_rows:
            self.flush()

    def flush(self) -> None:
        """Commit the buffered frames as one chunk (no-op when empty).

        On an error (a full disk, say) nothing is committed, the buffer is kept and the
        manifest still names exactly the chunks committed before.
        """
        if not self._ref:
            return
        m = self.manifest
        index = len(m["datasets"]["trajectory"])
        name = f"part-{index:06d}.parquet"
        cols: dict[str, Any] = {
            k: np.concatenate([f[k] for f in self._traj]) for k in TRAJECTORY_SCHEMA.names
        }
        for k in NULLABLE:
            v = cols[k]
            cols[k] = pa.array(v, type=pa.float64(), mask=~np.isfinite(v))
        traj = pa.Table.from_pydict(cols, schema=TRAJECTORY_SCHEMA)
        ref = pa.Table.from_pylist(self._ref, schema=REFERENCE_SCHEMA)
        entries = {}
        for dataset, table in (("trajectory", traj), ("reference", ref)):
            data = _parquet_bytes(table)
            atomic_write_bytes(self.run_dir / dataset / name, data)
            entries[dataset] = {
                "file": f"{dataset}/{name}",
                "sha256": sha256_bytes(data),
                "rows": table.num_rows,
                "t_first": float(self._ref[0]["t"]),
                "t_last": float(self._ref[-1]["t"]),
            }
        ck = self._checkpoint() if self._checkpoint else None
        new = json.loads(json.dumps(m))  # the manifest changes only once it is on disk
        for dataset, entry in entries.items():
            new["datasets"][dataset].append(entry)
        new["frames"] += len(self._ref)
        new["last_step"] = int(self._last_step) if self._last_step is not None else None
        if ck is not None:
            new["checkpoint"] = ck
        atomic_write_json(self.run_dir / MANIFEST, new)
        self.manifest.clear()
        self.manifest.update(new)
        if ck is not None:
            ckpt.prune(self.run_dir, keep=ck["file"])
        self._traj.clear()
        self._ref.clear()
        self._rows = 0

    def close(self, *, complete: bool) -> None:
        """Commit what is buffered and mark the run complete (or not)."""
        self.flush()
        new = dict(self.manifest, complete=bool(complete))
        atomic_write_json(self.run_dir / MANIFEST, new)
        self.manifest["complete"] = bool(complete)


def committed_files(run_dir: str | Path, dataset: str = "trajectory") -> list[Path]:
    """The files of ``dataset`` the manifest names, in commit order."""
    m = read_manifest(run_dir)
    if m is None:
        raise ManifestError(f"{run_dir}: no manifest.json")
    return [Path(run_dir) / e["file"] for e in m["datasets"].get(dataset, [])]


def read_committed(run_dir: str | Path, dataset: str = "trajectory") -> pa.Table:
    """Every committed row of ``dataset`` (only the chunks the manifest names)."""
    files = committed_files(run_dir, dataset)
    schema = TRAJECTORY_SCHEMA if dataset == "trajectory" else REFERENCE_SCHEMA
    if not files:
        return schema.empty_table()
    return ds.dataset([str(f) for f in files], format="parquet").to_table()


def content_hash(run_dir: str | Path, dataset: str = "trajectory") -> str:
    """SHA-256 of the committed rows of ``dataset``, independent of how they were chunked.

    Rows are sorted by (t, robot) (by t for ``reference``); the hash covers each column's
    name, Arrow type, null mask and raw little-endian value bytes, so two datasets hash alike
    exactly when they hold bitwise the same values (NaN payloads and the sign of zero count).
    """
    table = read_committed(run_dir, dataset)
    keys = [k for k in ("t", "robot") if k in table.column_names]
    table = table.sort_by([(k, "ascending") for k in keys])
    h = hashlib.sha256()
    h.update(f"rows={table.num_rows};".encode())
    for name in table.column_names:
        col = table.column(name).combine_chunks()
        h.update(f"{name}:{col.type};".encode())
        if col.null_count:
            h.update(np.asarray(col.is_null(), dtype=np.bool_).tobytes())
        values = col.fill_null(False if pa.types.is_boolean(col.type) else 0)
        arr = np.asarray(values.to_numpy(zero_copy_only=False))
        h.update(np.ascontiguousarray(arr, dtype=arr.dtype.newbyteorder("<")).tobytes())
    return h.hexdigest()


def verify(run_dir: str | Path) -> list[str]:
    """Check every chunk (and the checkpoint) named in the manifest against its checksum;
    return the problems found (empty when the run directory is intact)."""
    try:
        m = read_manifest(run_dir)
    except ManifestError as exc:
        return [str(exc)]
    if m is None:
        return ["no manifest.json"]
    problems = []
    named = [e for entries in m["datasets"].values() for e in entries]
    if m.get("checkpoint") and "sha256" in m["checkpoint"]:
        named.append(m["checkpoint"])
    for e in named:
        p = Path(run_dir) / e["file"]
        if not p.is_file():
            problems.append(f"{e['file']}: missing")
        elif sha256_file(p) != e["sha256"]:
            problems.append(f"{e['file']}: checksum mismatch")
    return problems
