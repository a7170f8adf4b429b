"""Checkpoints: the full state of a run, written atomically beside each committed chunk.

A checkpoint is one ``.npz`` file (``checkpoint/step-NNNNNNNNNNNN.npz``) of plain arrays: the
step, robot ids, alive mask, vehicle state block, next id, the index of the next scheduled
event, and the random generator's state as JSON text (``bit_generator.state``). No object
arrays are written and files are read with ``allow_pickle=False``, so loading one never runs
code. The manifest names the newest checkpoint with its SHA-256; a checkpoint is removed only
after a newer one is named there, so after a crash at any moment the manifest's checkpoint
exists and matches its checksum.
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
FORMAT = "swarmfield-checkpoint/1"
_KEYS = ("format", "step", "ids", "alive", "x", "next_id", "event_index", "rng")


class CheckpointError(ValueError):
    """A checkpoint that cannot be restored (missing, changed, or not ours)."""


def save(run_dir: str | Path, sim: Simulation) -> dict[str, Any]:
    """Write ``sim``'s state atomically; return its manifest entry (file, step, sha256)."""
    run_dir = Path(run_dir)
    (run_dir / CHECKPOINT_DIR).mkdir(exist_ok=True)
    s = sim.state
    name = f"{CHECKPOINT_DIR}/step-{s.step:012d}.npz"
    buf = io.BytesIO()
    np.savez(
        buf,
        format=np.array(FORMAT),
        step=np.int64(s.step),
        ids=np.ascontiguousarray(s.ids, dtype=np.int64),
        alive=np.ascontiguousarray(s.alive, dtype=np.bool_),
        x=np.ascontiguousarray(s.x, dtype=np.float64),
        next_id=np.int64(s.next_id),
        event_index=np.int64(sim.event_index),
        rng=np.array(json.dumps(sim.rng.bit_generator.state)),
    )
    data = buf.getvalue()
    atomic_write_bytes(run_dir / name, data)
    return {"file": name, "step": int(s.step), "sha256": sha256_bytes(data)}


def load(run_dir: str | Path, entry: dict[str, Any], sim: Simulation) -> None:
    """Restore ``sim``'s state, generator and event position from the checkpoint ``entry``."""
    from swarmfield.engine import SwarmState

    path = Path(run_dir) / str(entry["file"])
    if not path.is_file():
        raise CheckpointError(f"{path}: the checkpoint named in manifest.json is missing")
    if "sha256" in entry and sha256_file(path) != entry["sha256"]:
        raise CheckpointError(f"{path}: checksum mismatch (the file was changed)")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in _KEYS if k not in z.files]
            if missing:
                raise CheckpointError(f"{path}: not a swarmfield checkpoint (no {missing[0]!r})")
            if str(z["format"]) != FORMAT:
                raise CheckpointError(f"{path}: format {str(z['format'])!r}, expected {FORMAT}")
            step = int(z["step"])
            ids = z["ids"].astype(np.int64)
            alive = z["alive"].astype(bool)
            x = z["x"].astype(np.float64)
            next_id = int(z["next_id"])
            event_index = int(z["event_index"])
            rng_state = json.loads(str(z["rng"]))
    except CheckpointError:
        raise
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        # A truncated or overwritten file (np.load reads a zip archive).
        raise CheckpointError(f"{path}: cannot read the checkpoint ({exc})") from None
    n_cols = len(sim.model.vehicle.columns)
    shapes_ok = x.ndim == 2 and x.shape[1] == n_cols and ids.shape == alive.shape == x.shape[:1]
    if not shapes_ok:
        raise CheckpointError(f"{path}: state of shape {x.shape} does not fit the scenario")
    if step != int(entry.get("step", step)):
        raise CheckpointError(f"{path}: holds step {step}, the manifest says {entry['step']}")
    if rng_state.get("bit_generator") != sim.rng.bit_generator.state["bit_generator"]:
        raise CheckpointError(f"{path}: random generator {rng_state.get('bit_generator')!r}")
    sim.state = SwarmState(step=step, ids=ids, alive=alive, x=x, next_id=next_id)
    sim.rng.bit_generator.state = rng_state
    sim.restore_events(event_index)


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
