"""The recorder: observes the run from outside and streams frames to Parquet chunks.

Layout under the run directory::

    trajectory/part-000000.parquet …   one row per robot per recorded instant
    reference/part-000000.parquet …    one row per recorded instant (the formation centre)
    groups/part-000000.parquet …       one row per group per recorded instant (its formation)
    manifest.json                      committed chunks with their SHA-256, the last checkpoint

A chunk is written aside and renamed into place when complete (:mod:`swarmfield.record.atomic`);
the manifest is rewritten atomically after each chunk, so after a crash at any moment every
chunk named in the manifest is complete and matches its checksum. Memory is bounded by one
chunk (``chunk_frames`` frames or ``chunk_rows`` rows, whichever comes first).

The columns depend on the run: ``z`` (trajectory) and ``center_z``, ``attract_z`` (reference)
in 3D runs only (:func:`trajectory_schema`, :func:`reference_schema`, :func:`groups_schema`);
``center_est_x``, ``center_est_y`` (+ ``center_est_z``: each robot's estimate of the formation
centre) in runs whose centre is estimated (``sensing.center = "estimated"``); ``leader`` (the
leader's id, null when there is none) in ``reference/``. The manifest's ``layout`` records
which of these optional columns the run writes. A run directory keeps the layout it was
started with: one written before groups existed (manifest format ``swarmfield-run/1``: no
``group`` column, no ``groups/``) or before the decentralised columns (no ``layout``: no
``leader``, no ``center_est_*``) is continued in that layout by ``run --resume``.

Commit order of a chunk: trajectory file, reference file, groups file, checkpoint, manifest
(the commit point), then the previous checkpoint is removed. A crash before the manifest is
rewritten can leave one complete, correct chunk that the manifest does not name yet;
``run --resume`` deletes it and writes it again. :func:`committed_files` and
:func:`content_hash` read only what the manifest names.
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

FORMAT = "swarmfield-run/2"
#: Runs written before groups and 3D: 2D, no ``group`` column, no ``groups/`` dataset.
LEGACY_FORMAT = "swarmfield-run/1"
MANIFEST = "manifest.json"
#: The datasets of a run directory, in commit order.
DATASETS = ("trajectory", "reference", "groups")


def _f(name: str, unit: str | None = None) -> pa.Field:
    return pa.field(name, pa.float64(), metadata=None if unit is None else {"unit": unit})


def trajectory_schema(dim: int = 2, *, groups: bool = True, center_est: bool = False) -> pa.Schema:
    """Columns of ``trajectory/``: t, robot, x, y (+ z in 3D), heading, speed, alive, nearest,
    clearance (+ group: the robot's group name; absent only in runs of format
    ``swarmfield-run/1``) (+ with ``center_est``: center_est_x, center_est_y (+ center_est_z),
    the robot's estimate of the formation centre, ft)."""
    fields = [_f("t", "s"), pa.field("robot", pa.int64()), _f("x", "ft"), _f("y", "ft")]
    if dim == 3:
        fields.append(_f("z", "ft"))
    fields += [
        _f("heading", "rad"),  # direction of motion in the x–y plane
        _f("speed", "ft/s"),
        pa.field("alive", pa.bool_()),
        # null: no live neighbour within the avoidance cut-off (or avoidance off, or lost)
        _f("nearest", "ft"),
        # null: no obstacle in the scenario (or the robot is lost)
        _f("clearance", "ft"),
    ]
    if groups:
        fields.append(pa.field("group", pa.string()))
    if center_est:
        fields += [_f(f"center_est_{a}", "ft") for a in "xyz"[:dim]]
    return pa.schema(fields)


#: The formation columns of ``reference/`` (the first group's) and of ``groups/`` (each
#: group's): the formation in force at that instant (after any ``set`` event).
BAND_FIELDS = (
    _f("ring_radius", "ft"),  # r*, 0: no band
    _f("d_c", "ft"),
    _f("band_x", "ft"),  # semi-axis along the formation frame's x (a 3D ring: its plane's e1)
    _f("band_y", "ft"),  # semi-axis along y (a 3D ring: e2)
)
#: 3D only, in ``groups/``: the shell's third semi-axis and the ring's plane normal.
BAND_FIELDS_3D = (
    _f("band_z", "ft"),  # shell: semi-axis along the frame's z; ring: 0
    _f("normal_x"),  # ring: unit normal of its plane in the formation frame; shell: NaN
    _f("normal_y"),
    _f("normal_z"),
    pa.field("shape", pa.string()),  # "ring" or "shell"
)


def reference_schema(dim: int = 2, *, leader: bool = False) -> pa.Schema:
    """Columns of ``reference/``: t, the centre (+ center_z in 3D), heading, the attractive
    point (+ attract_z), the first group's avoidance distance, the live robots and the first
    group's formation in force (:data:`BAND_FIELDS`) (+ with ``leader``: the id of the robot
    that knows the reference, the one in force for the step from that instant; null without an
    estimated centre or once no leader is left)."""
    fields = [_f("t", "s"), _f("center_x", "ft"), _f("center_y", "ft")]
    if dim == 3:
        fields.append(_f("center_z", "ft"))
    fields += [_f("heading", "rad"), _f("attract_x", "ft"), _f("attract_y", "ft")]
    if dim == 3:
        fields.append(_f("attract_z", "ft"))
    fields += [_f("avoid_distance", "ft"), pa.field("alive_count", pa.int64()), *BAND_FIELDS]
    if leader:
        fields.append(pa.field("leader", pa.int64()))
    return pa.schema(fields)


def groups_schema(dim: int = 2) -> pa.Schema:
    """Columns of ``groups/``: t, group, its live robots, its avoidance distance D (ft; NaN
    without avoidance) and its formation in force (:data:`BAND_FIELDS`, + 3D ones)."""
    fields = [
        _f("t", "s"),
        pa.field("group", pa.string()),
        pa.field("alive_count", pa.int64()),
        _f("avoid_distance", "ft"),
        *BAND_FIELDS,
    ]
    if dim == 3:
        fields += list(BAND_FIELDS_3D)
    return pa.schema(fields)


#: The 2D layouts (a 3D run adds z, center_z, attract_z and the 3D band columns).
TRAJECTORY_SCHEMA = trajectory_schema(2)
REFERENCE_SCHEMA = reference_schema(2)
GROUPS_SCHEMA = groups_schema(2)
#: Trajectory columns whose "none" (inf from the engine) is stored as null.
NULLABLE = ("nearest", "clearance")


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


_CHUNK_NAME = re.compile(r"^(trajectory|reference|groups)/part-[0-9]{6,}\.parquet$")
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


def new_manifest(*, center_est: bool = False) -> dict[str, Any]:
    """An empty manifest; its ``layout`` names the optional columns the run writes
    (``leader`` in reference/, always; ``center_est`` in trajectory/ when the centre is
    estimated)."""
    return {
        "format": FORMAT,
        "complete": False,
        "frames": 0,
        "last_step": None,
        "datasets": {name: [] for name in DATASETS},
        "checkpoint": None,
        "layout": {"leader": True, "center_est": bool(center_est)},
    }


def layout(manifest: dict[str, Any]) -> dict[str, bool]:
    """The optional columns a run writes: ``leader`` (reference/) and ``center_est``
    (trajectory/). A manifest written before they existed (no ``layout``) has neither."""
    got = manifest.get("layout")
    got = got if isinstance(got, dict) else {}
    return {k: bool(got.get(k, False)) for k in ("leader", "center_est")}


def is_legacy(manifest: dict[str, Any]) -> bool:
    """True for a run of format ``swarmfield-run/1`` (2D, no groups: no ``group`` column and
    no ``groups/`` dataset)."""
    return str(manifest.get("format")) == LEGACY_FORMAT


def _parquet_bytes(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def _names_column(index: np.ndarray, names: tuple[str, ...]) -> pa.Array:
    """Group names (a string column) from each row's index into ``names``."""
    codes = pa.array(np.asarray(index, dtype=np.int32), type=pa.int32())
    return pa.DictionaryArray.from_arrays(codes, pa.array(list(names), pa.string())).cast(
        pa.string()
    )


class Recorder:
    """Buffers frames and commits them in chunks.

    Parameters
    ----------
    run_dir : the run directory (must exist).
    chunk_frames, chunk_rows : commit a chunk when either is reached.
    checkpoint : called after each chunk's data is on disk and before the manifest names it;
        writes a checkpoint and returns its manifest entry (``file``, ``step``, ``sha256``).
    manifest : an existing manifest to continue (resume); chunks it names are kept, and its
        format decides the layout (:func:`is_legacy`).
    dim : 2 or 3 (3D adds ``z``, ``center_z``, ``attract_z`` and the 3D band columns).
    group_names : the groups' names; a robot's ``group`` in :meth:`frame` indexes them.
    center_est : the run's centre is estimated: trajectory/ holds each robot's estimate
        (``center_est_*``). A continued manifest's ``layout`` decides instead (:func:`layout`).
    """

    def __init__(
        self,
        run_dir: str | Path,
        *,
        chunk_frames: int = 100,
        chunk_rows: int = 2_000_000,
        checkpoint: Callable[[], dict[str, Any]] | None = None,
        manifest: dict[str, Any] | None = None,
        dim: int = 2,
        group_names: tuple[str, ...] | list[str] = ("default",),
        center_est: bool = False,
    ) -> None:
        self.run_dir = Path(run_dir)
        self.chunk_frames = chunk_frames
        self.chunk_rows = chunk_rows
        self._checkpoint = checkpoint
        self.manifest = manifest if manifest is not None else new_manifest(center_est=center_est)
        self.dim = int(dim)
        self.group_names = tuple(str(g) for g in group_names)
        self.legacy = is_legacy(self.manifest)
        if self.legacy and (self.dim != 2 or len(self.group_names) != 1):
            raise ValueError(
                f"a run of format {LEGACY_FORMAT} holds one 2D group; this one has "
                f"{len(self.group_names)} groups in {self.dim}D"
            )
        self.layout = layout(self.manifest)
        self.schemas = {
            "trajectory": trajectory_schema(
                self.dim, groups=not self.legacy, center_est=self.layout["center_est"]
            ),
            "reference": reference_schema(self.dim, leader=self.layout["leader"]),
        }
        if not self.legacy:
            self.schemas["groups"] = groups_schema(self.dim)
        for name in self.schemas:
            (self.run_dir / name).mkdir(parents=True, exist_ok=True)
        self._traj: list[dict[str, np.ndarray]] = []
        self._ref: list[dict[str, Any]] = []
        self._groups: list[dict[str, Any]] = []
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
        positions: np.ndarray,
        headings: np.ndarray,
        speeds: np.ndarray,
        nearest: np.ndarray,
        clearance: np.ndarray,
        center: np.ndarray,
        heading: float,
        attract: np.ndarray | None,
        avoid_distance: float,
        band: tuple[float, float, float, float] | None = None,
        group: np.ndarray | None = None,
        group_distances: np.ndarray | None = None,
        group_bands: list[dict[str, Any]] | None = None,
        center_est: np.ndarray | None = None,
        leader: int | None = None,
    ) -> None:
        """Record one instant (copies what it keeps). Commits a chunk when one is full.

        ``positions`` (N, dim) ft, ``headings`` rad and ``speeds`` ft/s (N,) are the robots';
        ``center`` (dim,), ``heading`` and ``attract`` (dim,) the reference's. ``band`` is the
        first group's formation in force, (ring_radius, d_c, band_x, band_y) ft (see
        :func:`swarmfield.metrics.band_axes`); NaN when not given. ``group`` (N,) indexes
        :attr:`group_names` (all 0 when None); ``group_distances`` (G,) is each group's
        avoidance distance D (ft) and ``group_bands`` each group's formation columns (the
        names of :data:`BAND_FIELDS` and, in 3D, :data:`BAND_FIELDS_3D`; missing ones are
        NaN). ``nearest`` and ``clearance`` are stored as null where they are not finite (no
        neighbour within the cut-off, no obstacle). ``center_est`` (N, dim) ft is each robot's
        estimate of the centre (stored when the layout has ``center_est``; NaN when not
        given), ``leader`` the leader's id (null when None)."""
        if not self.wants(step):
            raise ValueError(f"frame at step {step} is not after step {self._last_step}")
        n = ids.shape[0]
        p = np.asarray(positions)
        if p.ndim != 2 or p.shape[1] != self.dim or p.shape[0] != n:
            raise ValueError(f"positions of shape {p.shape}, expected ({n}, {self.dim})")
        g = np.zeros(n, np.int64) if group is None else np.asarray(group, dtype=np.int64)
        rows = {
            "t": np.full(n, t),
            "robot": ids.astype(np.int64, copy=True),
            "x": p[:, 0].astype(np.float64, copy=True),
            "y": p[:, 1].astype(np.float64, copy=True),
            "heading": np.asarray(headings, dtype=np.float64).copy(),
            "speed": np.asarray(speeds, dtype=np.float64).copy(),
            "alive": np.asarray(alive, dtype=np.bool_).copy(),
            "nearest": nearest.astype(np.float64, copy=True),
            "clearance": clearance.astype(np.float64, copy=True),
            "group": g.copy(),
        }
        if self.dim == 3:
            rows["z"] = p[:, 2].astype(np.float64, copy=True)
        if self.layout["center_est"]:
            est = np.full((n, self.dim), np.nan) if center_est is None else np.asarray(center_est)
            if est.shape != (n, self.dim):
                raise ValueError(f"center_est of shape {est.shape}, expected ({n}, {self.dim})")
            for k, a in enumerate("xyz"[: self.dim]):
                rows[f"center_est_{a}"] = est[:, k].astype(np.float64, copy=True)
        self._traj.append(rows)
        nan3 = (np.nan,) * self.dim
        a = nan3 if attract is None else tuple(float(v) for v in np.asarray(attract)[: self.dim])
        c = tuple(float(v) for v in np.asarray(center)[: self.dim])
        ring, d_c, bx, by = (np.nan,) * 4 if band is None else (float(v) for v in band)
        ref = {
            "t": t,
            "center_x": c[0],
            "center_y": c[1],
            "heading": float(heading),
            "attract_x": a[0],
            "attract_y": a[1],
            "avoid_distance": float(avoid_distance),
            "alive_count": int(np.count_nonzero(alive)),
            "ring_radius": ring,
            "d_c": d_c,
            "band_x": bx,
            "band_y": by,
        }
        if self.dim == 3:
            ref["center_z"], ref["attract_z"] = c[2], a[2]
        if self.layout["leader"]:
            ref["leader"] = None if leader is None else int(leader)
        self._ref.append(ref)
        if not self.legacy:
            self._group_rows(t, alive, g, group_distances, group_bands)
        self._rows += n
        self._last_step = step
        if len(self._ref) >= self.chunk_frames or self._rows >= self.chunk_rows:
            self.flush()

    def _group_rows(
        self,
        t: float,
        alive: np.ndarray,
        group: np.ndarray,
        distances: np.ndarray | None,
        bands: list[dict[str, Any]] | None,
    ) -> None:
        """One row per group for the frame at ``t`` (see :func:`groups_schema`)."""
        count = len(self.group_names)
        live = np.bincount(group[np.asarray(alive, dtype=bool)], minlength=count)
        names = self.schemas["groups"].names
        for k, name in enumerate(self.group_names):
            row: dict[str, Any] = {c: np.nan for c in names}
            if "shape" in row:
                row["shape"] = None
            if bands is not None:
                row.update({c: v for c, v in bands[k].items() if c in row})
            row.update(
                t=t,
                group=name,
                alive_count=int(live[k]),
                avoid_distance=np.nan if distances is None else float(distances[k]),
            )
            self._groups.append(row)

    def _trajectory_table(self) -> pa.Table:
        schema = self.schemas["trajectory"]
        cols: dict[str, Any] = {}
        for k in schema.names:
            if k == "group":
                g = np.concatenate([f["group"] for f in self._traj])
                cols[k] = _names_column(g, self.group_names)
                continue
            v = np.concatenate([f[k] for f in self._traj])
            if k in NULLABLE:
                v = pa.array(v, type=pa.float64(), mask=~np.isfinite(v))
            cols[k] = v
        return pa.Table.from_pydict(cols, schema=schema)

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
        tables = {
            "trajectory": self._trajectory_table(),
            "reference": pa.Table.from_pylist(self._ref, schema=self.schemas["reference"]),
        }
        if "groups" in self.schemas:
            tables["groups"] = pa.Table.from_pylist(self._groups, schema=self.schemas["groups"])
        entries = {}
        for dataset, table in tables.items():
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
            new["datasets"].setdefault(dataset, []).append(entry)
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
        self._groups.clear()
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
    if not files:
        schema = {"trajectory": TRAJECTORY_SCHEMA, "groups": GROUPS_SCHEMA}.get(
            dataset, REFERENCE_SCHEMA
        )
        return schema.empty_table()
    return ds.dataset([str(f) for f in files], format="parquet").to_table()


def content_hash(run_dir: str | Path, dataset: str = "trajectory") -> str:
    """SHA-256 of the committed rows of ``dataset``, independent of how they were chunked.

    Rows are sorted by (t, robot) (by t for ``reference``, by (t, group) for ``groups``);
    the hash covers each column's name, Arrow type, null mask and raw little-endian value
    bytes (a string column: its distinct values in order of appearance and each row's index
    into them), so two datasets hash alike exactly when they hold bitwise the same values
    (NaN payloads and the sign of zero count).
    """
    table = read_committed(run_dir, dataset)
    order = ("t", "group") if dataset == "groups" else ("t", "robot")
    keys = [k for k in order if k in table.column_names]
    table = table.sort_by([(k, "ascending") for k in keys])
    h = hashlib.sha256()
    h.update(f"rows={table.num_rows};".encode())
    for name in table.column_names:
        col = table.column(name).combine_chunks()
        h.update(f"{name}:{col.type};".encode())
        if col.null_count:
            h.update(np.asarray(col.is_null(), dtype=np.bool_).tobytes())
        if pa.types.is_string(col.type) or pa.types.is_large_string(col.type):
            enc = col.fill_null("").dictionary_encode()
            h.update(json.dumps(enc.dictionary.to_pylist()).encode())
            h.update(np.asarray(enc.indices, dtype="<i8").tobytes())
            continue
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
