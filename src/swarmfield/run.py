"""Running a scenario to a run directory: the loop that owns recording, checkpoints and Ctrl-C.

Output layout of ``swarmfield run --out DIR`` (a promise to users; later versions only add):

- ``scenario.toml``  the fully resolved scenario (``swarmfield run DIR/scenario.toml`` reruns it)
- ``trajectory/``    Parquet dataset: t, robot, x, y, heading, speed, alive (+ nearest, clearance)
- ``reference/``     Parquet dataset: t, center_x, center_y (+ heading, attract_x, attract_y, …)
- ``metrics.json``   summary metrics, each named with its unit
- ``formation.png``  a Fig. 4-style plot
- ``manifest.json``, ``checkpoint/``  what is committed, and the state to resume from
"""

from __future__ import annotations

import io
import json
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from swarmfield import engine
from swarmfield.engine import SwarmState
from swarmfield.record.atomic import atomic_write_bytes, atomic_write_json, atomic_write_text
from swarmfield.record.recorder import MANIFEST, Recorder, read_manifest
from swarmfield.result import Result
from swarmfield.scenario.load import ScenarioError, load_scenario
from swarmfield.scenario.schema import Scenario
from swarmfield.simulation import Simulation

CHECKPOINT_DIR = "checkpoint"


class RunInterrupted(KeyboardInterrupt):
    """The run was stopped by SIGINT after committing what it had; carries the Result."""

    def __init__(self, result: Result) -> None:
        super().__init__("interrupted")
        self.result = result


class OutputDirError(ScenarioError):
    """The output directory cannot be used (not empty and not a swarmfield run)."""


def is_run_dir(path: Path) -> bool:
    """True when ``path`` holds a swarmfield run (it has our manifest)."""
    m = read_manifest(path) if (path / MANIFEST).is_file() else None
    return bool(m and str(m.get("format", "")).startswith("swarmfield-run/"))


def prepare_out_dir(out: Path, *, force: bool) -> None:
    """Create ``out`` or check it may be written; clear a previous run's files in it."""
    if out.exists() and not out.is_dir():
        raise OutputDirError(f"--out {out}: exists and is not a directory")
    if out.is_dir() and any(out.iterdir()):
        if not (is_run_dir(out) or force):
            raise OutputDirError(
                f"--out {out}: directory is not empty and is not a swarmfield run; "
                "use --force to write into it"
            )
        _clear_run_files(out)
    out.mkdir(parents=True, exist_ok=True)


def _clear_run_files(out: Path) -> None:
    """Remove what a previous run wrote (only our own names; nothing else is touched)."""
    for sub in ("trajectory", "reference", CHECKPOINT_DIR):
        d = out / sub
        if d.is_dir():
            for f in d.iterdir():
                if f.is_file() and (f.suffix in (".parquet", ".npz", ".tmp")):
                    f.unlink()
    for name in (MANIFEST, "metrics.json", "scenario.toml"):
        (out / name).unlink(missing_ok=True)


# -- checkpoints ----------------------------------------------------------------------------


def save_checkpoint(out: Path, sim: Simulation) -> str:
    """Write the full state (RNG included) atomically; keep only the newest. Returns its name."""
    d = out / CHECKPOINT_DIR
    d.mkdir(exist_ok=True)
    s = sim.state
    name = f"{CHECKPOINT_DIR}/step-{s.step:010d}.npz"
    buf = io.BytesIO()
    np.savez(
        buf,
        step=np.int64(s.step),
        ids=s.ids,
        alive=s.alive,
        x=s.x,
        next_id=np.int64(s.next_id),
        event_index=np.int64(sim.event_index),
        rng=np.array(json.dumps(sim.rng.bit_generator.state)),
    )
    atomic_write_bytes(out / name, buf.getvalue())
    for old in d.glob("step-*.npz"):
        if f"{CHECKPOINT_DIR}/{old.name}" != name:
            old.unlink(missing_ok=True)
    return name


def load_checkpoint(out: Path, name: str, sim: Simulation) -> None:
    """Restore ``sim``'s state and RNG from a checkpoint (no pickle is ever loaded)."""
    with np.load(out / name, allow_pickle=False) as z:
        sim.state = SwarmState(
            step=int(z["step"]),
            ids=z["ids"].astype(np.int64),
            alive=z["alive"].astype(bool),
            x=z["x"].astype(np.float64),
            next_id=int(z["next_id"]),
        )
        sim.rng.bit_generator.state = json.loads(str(z["rng"]))
        sim.restore_events(int(z["event_index"]))


# -- the loop -------------------------------------------------------------------------------


def _record(rec: Recorder, sim: Simulation, state: SwarmState, diag: engine.Diagnostics) -> None:
    ref = sim.model.reference.at(engine.time_of(sim.model, state))
    rec.frame(
        step=state.step,
        t=engine.time_of(sim.model, state),
        ids=state.ids,
        alive=state.alive,
        x=state.x,
        nearest=diag.nearest,
        clearance=diag.clearance,
        center=ref.center,
        heading=ref.heading,
        attract=ref.attract,
        avoid_distance=diag.distance,
    )


def run(
    scenario: Scenario | str | Path | dict[str, Any] | None = None,
    out: str | Path | None = None,
    *,
    overrides: tuple[str, ...] | list[str] = (),
    force: bool = False,
    resume: bool = False,
    plots: bool = True,
    progress: Callable[[float, float], None] | None = None,
) -> Result:
    """Run a scenario to ``out`` (a temporary directory when None) and return its Result.

    With ``resume=True``, ``out`` must hold an interrupted run; it continues from its last
    checkpoint and produces the same trajectory, bit for bit, as an uninterrupted run.
    SIGINT commits the current chunk, writes metrics for what ran and raises
    :class:`RunInterrupted`.
    """
    if out is None:
        import tempfile

        out = tempfile.mkdtemp(prefix="swarmfield-")
    out = Path(out)
    skip: int | None = None
    if resume:
        sim, manifest = _resume(out)
        if manifest is not None and manifest.get("complete"):
            return Result(out)
        skip = sim.state.step if manifest is not None else None
    else:
        sc = load_scenario(scenario, overrides=overrides)
        prepare_out_dir(out, force=force)
        atomic_write_text(out / "scenario.toml", tomli_w.dumps(sc.to_dict()))
        sim = Simulation(sc)
        manifest = None
    sc = sim.scenario
    recorder = Recorder(
        out,
        chunk_frames=sc.record.chunk_frames,
        checkpoint=lambda step: save_checkpoint(out, sim),
        manifest=manifest,
    )
    stride = sc.record_stride
    total = sc.steps

    stop = {"flag": False}
    previous = None
    try:
        previous = signal.signal(signal.SIGINT, lambda *_: stop.__setitem__("flag", True))
    except ValueError:  # not in the main thread: no handler, Ctrl-C is not ours to catch
        previous = None

    started = time.perf_counter()
    interrupted = False
    try:
        while sim.state.step < total:
            sim.apply_due_events()
            state = sim.state
            diag = sim.advance()
            if state.step % stride == 0 and state.step != skip:
                _record(recorder, sim, state, diag)
            if progress is not None and sim.state.step % 100 == 0:
                progress(sim.t, total * sc.dt)
            if stop["flag"]:
                interrupted = True
                break
        if not interrupted and sim.state.step % stride == 0 and sim.state.step != skip:
            _, diag = sim.evaluate()
            _record(recorder, sim, sim.state, diag)
        recorder.close(complete=not interrupted)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    wall = time.perf_counter() - started

    result = Result(out)
    result.write_metrics(extra={"wall_time_s": wall, "complete": not interrupted})
    if plots:
        result.write_plots()
    if interrupted:
        raise RunInterrupted(result)
    return result


def _resume(out: Path) -> tuple[Simulation, dict[str, Any] | None]:
    manifest = read_manifest(out)
    if manifest is None or not (out / "scenario.toml").is_file():
        raise OutputDirError(f"--resume {out}: not a swarmfield run (no manifest.json)")
    sim = Simulation(out / "scenario.toml")
    ck = manifest.get("checkpoint")
    named = {e["file"] for entries in manifest["datasets"].values() for e in entries}
    for sub in ("trajectory", "reference"):  # drop anything the manifest does not name
        for f in (out / sub).glob("*"):
            if f.is_file() and f"{sub}/{f.name}" not in named:
                f.unlink()
    if manifest.get("complete"):
        return sim, manifest
    (out / "metrics.json").unlink(missing_ok=True)
    if ck is None:
        # Nothing was committed: start over, same scenario.
        return sim, None
    load_checkpoint(out, ck["file"], sim)
    manifest["complete"] = False
    atomic_write_json(out / MANIFEST, manifest)
    return sim, manifest
