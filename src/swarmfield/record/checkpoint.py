"""Checkpoints: the full state of a run, written atomically beside each committed chunk.

A checkpoint is one ``.npz`` file (``checkpoint/step-NNNNNNNNNNNN.npz``) of plain arrays: the
step, robot ids, alive mask, each robot's group, the vehicle state block with its column names,
the dimension, the groups' names, next id, the index of the next scheduled event, and the
random generator's state as JSON text (``bit_generator.state``). No object arrays are written
and files are read with ``allow_pickle=False``, so loading one never runs code. The manifest
names the newest checkpoint with its SHA-256; a checkpoint is removed only after a newer one
is named there, so after a crash at any moment the manifest's checkpoint exists and matches
its checksum.

A run with sensing (:mod:`swarmfield.sensing`) adds ``est`` (N, 8: each robot's estimate of
the centre, its velocity and the heading) and the history rings ``history`` (slots, N, 3) and
``est_history`` (slots, N, 8) of what the robots broadcast, so that a run with noise, delay
and loss resumes bit for bit (the noise and losses are functions of the step and the seed).
They are required exactly when the scenario has ``[sensing]``.

A large swarm's state may add ``neighbour_ref`` (N, 4: each robot's position when the fused
step's neighbour list was last built, and the list's radius): with it the resumed run adds
each robot's terms in the order the uninterrupted run does, so it too resumes bit for bit.
Optional: without it the list is built afresh, which changes the sums only in the order of
their additions.

Checkpoints of format ``swarmfield-checkpoint/1`` (written before groups and 3D) hold no
group, dimension or column names; they are restored for the scenarios they can describe (2D,
one group: every robot in it, the columns checked by count) and refused for the others.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from swarmfield.record.atomic import atomic_write_bytes, sha256_bytes, sha256_file

if TYPE_CHECKING:
    from swarmfield.simulation import Simulation

CHECKPOINT_DIR = "checkpoint"
FORMAT = "swarmfield-checkpoint/2"
#: Written before groups and 3D: no group, dim, columns or groups arrays.
LEGACY_FORMAT = "swarmfield-checkpoint/1"
_KEYS_V1 = ("format", "step", "ids", "alive", "x", "next_id", "event_index", "rng")
_KEYS = (*_KEYS_V1, "group", "dim", "columns", "groups")
#: With sensing only: the estimates and the history rings (:class:`~swarmfield.engine.SwarmState`).
SENSING_KEYS = ("est", "history", "est_history")
#: Optional: the neighbour list's build positions (``SwarmState.neighbour_ref``).
NEIGHBOUR_KEY = "neighbour_ref"


class CheckpointError(ValueError):
    """A checkpoint that cannot be restored (missing, changed, or not ours)."""


def save(run_dir: str | Path, sim: Simulation) -> dict[str, Any]:
    """Write ``sim``'s state atomically; return its manifest entry (file, step, sha256)."""
    run_dir = Path(run_dir)
    (run_dir / CHECKPOINT_DIR).mkdir(exist_ok=True)
    s = sim.state
    name = f"{CHECKPOINT_DIR}/step-{s.step:012d}.npz"
    buf = io.BytesIO()
    optional = {
        k: np.ascontiguousarray(getattr(s, k), dtype=np.float64)
        for k in (*SENSING_KEYS, NEIGHBOUR_KEY)
        if getattr(s, k) is not None
    }
    np.savez(
        buf,
        **optional,
        format=np.array(FORMAT),
        step=np.int64(s.step),
        ids=np.ascontiguousarray(s.ids, dtype=np.int64),
        alive=np.ascontiguousarray(s.alive, dtype=np.bool_),
        x=np.ascontiguousarray(s.x, dtype=np.float64),
        next_id=np.int64(s.next_id),
        event_index=np.int64(sim.event_index),
        rng=np.array(json.dumps(sim.rng.bit_generator.state)),
        group=np.ascontiguousarray(s.group, dtype=np.int64),
        dim=np.int64(s.dim),
        columns=np.array(list(sim.model.columns), dtype=np.str_),
        groups=np.array(list(sim.model.group_names), dtype=np.str_),
    )
    data = buf.getvalue()
    atomic_write_bytes(run_dir / name, data)
    return {"file": name, "step": int(s.step), "sha256": sha256_bytes(data)}


def _read(path: Path) -> dict[str, Any]:
    """The arrays of the checkpoint at ``path`` (format checked, keys complete)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if "format" not in z.files:
                raise CheckpointError(f"{path}: not a swarmfield checkpoint (no 'format')")
            fmt = str(z["format"])
            if fmt not in (FORMAT, LEGACY_FORMAT):
                raise CheckpointError(
                    f"{path}: format {fmt!r}, expected {FORMAT} (or {LEGACY_FORMAT})"
                )
            keys = _KEYS if fmt == FORMAT else _KEYS_V1
            missing = [k for k in keys if k not in z.files]
            if missing:
                raise CheckpointError(f"{path}: not a swarmfield checkpoint (no {missing[0]!r})")
            out: dict[str, Any] = {
                "format": fmt,
                "step": int(z["step"]),
                "ids": z["ids"].astype(np.int64),
                "alive": z["alive"].astype(bool),
                "x": z["x"].astype(np.float64),
                "next_id": int(z["next_id"]),
                "event_index": int(z["event_index"]),
                "rng": json.loads(str(z["rng"])),
            }
            if fmt == FORMAT:
                out["group"] = z["group"].astype(np.int64)
                out["dim"] = int(z["dim"])
                out["columns"] = tuple(str(c) for c in z["columns"].reshape(-1))
                out["groups"] = tuple(str(g) for g in z["groups"].reshape(-1))
                for k in (*SENSING_KEYS, NEIGHBOUR_KEY):
                    if k in z.files:
                        out[k] = z[k].astype(np.float64)
            return out
    except CheckpointError:
        raise
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        # A truncated or overwritten file (np.load reads a zip archive).
        raise CheckpointError(f"{path}: cannot read the checkpoint ({exc})") from None


def _check_fits(path: Path, c: dict[str, Any], sim: Simulation) -> None:
    """Refuse a checkpoint that does not describe ``sim``'s scenario."""
    model = sim.model
    x, ids, alive = c["x"], c["ids"], c["alive"]
    if c["format"] == LEGACY_FORMAT:
        if model.dim != 2 or len(model.groups) != 1:
            raise CheckpointError(
                f"{path}: written by an older swarmfield ({LEGACY_FORMAT}: 2D, one group); "
                f"this scenario has {len(model.groups)} group(s) in {model.dim}D, so it "
                "cannot be restored from it"
            )
        c["group"] = np.zeros(ids.shape[0], np.int64)
        c["dim"] = 2
    else:
        if c["dim"] != model.dim:
            raise CheckpointError(f"{path}: a {c['dim']}D state; the scenario is {model.dim}D")
        if c["groups"] != model.group_names:
            raise CheckpointError(
                f"{path}: groups {', '.join(c['groups'])}; the scenario has "
                f"{', '.join(model.group_names)}"
            )
        if c["columns"] != model.columns:
            raise CheckpointError(
                f"{path}: state columns {', '.join(c['columns'])}; the scenario's are "
                f"{', '.join(model.columns)}"
            )
    n_cols = len(model.columns)
    g = c["group"]
    shapes_ok = (
        x.ndim == 2 and x.shape[1] == n_cols and ids.shape == alive.shape == g.shape == x.shape[:1]
    )
    if not shapes_ok:
        raise CheckpointError(f"{path}: state of shape {x.shape} does not fit the scenario")
    if g.size and (g.min() < 0 or g.max() >= len(model.groups)):
        raise CheckpointError(f"{path}: group index {int(g.max())} out of range")
    _check_sensing(path, c, sim)
    ref = c.get(NEIGHBOUR_KEY)
    if ref is not None and ref.shape != (x.shape[0], 4):
        raise CheckpointError(
            f"{path}: {NEIGHBOUR_KEY} of shape {ref.shape}; the state needs {(x.shape[0], 4)}"
        )


def _check_sensing(path: Path, c: dict[str, Any], sim: Simulation) -> None:
    """The sensing arrays are there exactly when the scenario has ``[sensing]``, in the
    shapes its state needs."""
    sp = sim.model.sensing
    have = [k for k in SENSING_KEYS if k in c]
    if sp is None:
        if have:
            raise CheckpointError(
                f"{path}: holds a sensing state ({have[0]}); the scenario has no [sensing]"
            )
        return
    if len(have) < len(SENSING_KEYS):
        raise CheckpointError(
            f"{path}: holds no sensing state (est, history, est_history); the scenario has "
            "[sensing], so it cannot be restored from it"
        )
    n = c["ids"].shape[0]
    want = {"est": (n, 8), "history": (sp.slots, n, 3), "est_history": (sp.slots, n, 8)}
    for k, shape in want.items():
        if c[k].shape != shape:
            raise CheckpointError(f"{path}: {k} of shape {c[k].shape}; sensing.delay needs {shape}")


def load(run_dir: str | Path, entry: dict[str, Any], sim: Simulation) -> None:
    """Restore ``sim``'s state, generator and event position from the checkpoint ``entry``."""
    from swarmfield.engine import SwarmState

    path = Path(run_dir) / str(entry["file"])
    if not path.is_file():
        raise CheckpointError(f"{path}: the checkpoint named in manifest.json is missing")
    if "sha256" in entry and sha256_file(path) != entry["sha256"]:
        raise CheckpointError(f"{path}: checksum mismatch (the file was changed)")
    c = _read(path)
    _check_fits(path, c, sim)
    step = c["step"]
    if step != int(entry.get("step", step)):
        raise CheckpointError(f"{path}: holds step {step}, the manifest says {entry['step']}")
    rng_state = c["rng"]
    if rng_state.get("bit_generator") != sim.rng.bit_generator.state["bit_generator"]:
        raise CheckpointError(f"{path}: random generator {rng_state.get('bit_generator')!r}")
    sim.state = SwarmState(
        step=step,
        ids=c["ids"],
        alive=c["alive"],
        x=c["x"],
        next_id=c["next_id"],
        group=c["group"],
        dim=c["dim"],
        est=c.get("est"),
        history=c.get("history"),
        est_history=c.get("est_history"),
        neighbour_ref=c.get(NEIGHBOUR_KEY),
    )
    sim.rng.bit_generator.state = rng_state
    sim.restore_events(c["event_index"])


def prune(run_dir: str | Path, keep: str | None) -> None:
    """Remove every checkpoint file (and leftover temporary file) except ``keep``."""
    d = Path(run_dir) / CHECKPOINT_DIR
    if not d.is_dir():
        return
    for f in d.iterdir():
        if not f.is_file() or f"{CHECKPOINT_DIR}/{f.name}" == keep:
            continue
        if (f.name.startswith("step-") and f.suffix == ".npz") or f.name.endswith(".tmp"):
            f.unlink(missing_ok=True)
