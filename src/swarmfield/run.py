"""Running a scenario to a run directory: the loop that owns recording, checkpoints and Ctrl-C.

Output layout of ``swarmfield run --out DIR`` (a promise to users; later versions only add):

- ``scenario.toml``  the fully resolved scenario (``swarmfield run DIR/scenario.toml`` reruns it)
- ``trajectory/``    Parquet dataset: t, robot, x, y (+ z in 3D), heading, speed, alive, nearest,
                     clearance, group (the robot's group name; "default" for a plain [swarm]),
                     and with ``sensing.center = "estimated"`` center_est_x, center_est_y
                     (+ center_est_z): each robot's estimate of the formation centre
- ``reference/``     Parquet dataset: t, center_x, center_y (+ center_z), heading, attract_x,
                     attract_y (+ attract_z), …, the first group's formation in force:
                     ring_radius, d_c, band_x, band_y, and leader (the leader's id; null
                     without an estimated centre or once no leader is left)
- ``groups/``        Parquet dataset, one row per group per instant: its live robots, its
                     avoidance distance and its formation in force (the same columns, + 3D ones)
- ``metrics.json``   summary metrics, each named with its unit
- ``formation.png``  a Fig. 4-style plot
- ``snapshots.png``  positions at t_b, t_m, t_f (Figs. 5–7 style)
- ``metrics.png``    metrics over time, event times marked
- ``manifest.json``, ``checkpoint/``  what is committed, and the state to resume from

Reliability (see docs/reliability.md): the scenario is validated and the model built before the
directory is touched; a directory that already holds a run (or anything else) is refused
unless ``force=True`` (``resume=True`` continues an interrupted run instead); every file is
written atomically; after SIGKILL at any moment the manifest names only complete chunks and a
checkpoint that exists; ``run(resume=True)`` continues from that checkpoint and writes bitwise
the same trajectory as an uninterrupted run. SIGINT or SIGTERM commits the current chunk,
writes metrics for what ran and raises :class:`RunInterrupted`; a second one stops at once
(committed data stays intact). A state that becomes non-finite stops the run with
:class:`~swarmfield.simulation.NonFiniteStateError` naming the robot, the time and the term,
after committing the frames recorded before it.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from swarmfield import engine
from swarmfield.engine import SwarmState
from swarmfield.metrics import band_axes, band_columns
from swarmfield.record import checkpoint as ckpt
from swarmfield.record.atomic import DiskFullError, atomic_write_json, atomic_write_text
from swarmfield.record.recorder import (
    MANIFEST,
    ManifestError,
    Recorder,
    new_manifest,
    read_manifest,
    verify,
)
from swarmfield.result import Result
from swarmfield.scenario.load import ScenarioError, load_scenario
from swarmfield.scenario.schema import Scenario
from swarmfield.sensing import leader_id
from swarmfield.simulation import NonFiniteStateError, Simulation

CHECKPOINT_DIR = ckpt.CHECKPOINT_DIR
#: The plots ``run`` writes (``Result.write_plots``).
PLOTS = ("formation.png", "snapshots.png", "metrics.png")
#: Exit status a shell reports for a process stopped by each signal we catch.
EXIT_STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}


class RunInterrupted(KeyboardInterrupt):
    """The run was stopped by SIGINT (or SIGTERM) after committing what it had."""

    def __init__(self, result: Result, signum: int = signal.SIGINT) -> None:
        super().__init__("interrupted")
        self.result = result
        self.signum = int(signum)

    @property
    def exit_status(self) -> int:
        """130 for SIGINT, 143 for SIGTERM (the shell convention 128 + signal)."""
        return EXIT_STATUS.get(signal.Signals(self.signum), 128 + self.signum)


class OutputDirError(ScenarioError):
    """The output directory cannot be used (not empty and not a swarmfield run, …)."""


def is_run_dir(path: Path) -> bool:
    """True when ``path`` holds a swarmfield run (it has our manifest)."""
    try:
        return read_manifest(path) is not None
    except ManifestError:
        return False


def prepare_out_dir(out: Path, *, force: bool) -> None:
    """Create ``out`` or check it may be written; with ``force``, clear a previous run's
    files in it (only swarmfield's own names). A non-empty directory is refused without
    ``force``: a previous run is never replaced silently."""
    if out.exists() and not out.is_dir():
        raise OutputDirError(f"--out {out}: exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not force:
        if is_run_dir(out):
            raise OutputDirError(
                f"--out {out}: already holds a swarmfield run; use --force to replace it, "
                f"or `swarmfield run --resume {out}` to continue it"
            )
        raise OutputDirError(
            f"--out {out}: directory is not empty and is not a swarmfield run; "
            "use --force to write into it"
        )
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputDirError(f"--out {out}: cannot create it ({exc.strerror or exc})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise OutputDirError(f"--out {out}: not writable")
    _clear_run_files(out)


def _clear_run_files(out: Path) -> None:
    """Remove what a previous run wrote (only our own names; nothing else is touched)."""
    for sub, pattern in (
        ("trajectory", "part-"),
        ("reference", "part-"),
        ("groups", "part-"),
        (CHECKPOINT_DIR, "step-"),
    ):
        d = out / sub
        if d.is_dir():
            for f in d.iterdir():
                ours = f.name.startswith(pattern) and f.suffix in (".parquet", ".npz")
                if f.is_file() and (ours or (f.name.startswith(".") and f.suffix == ".tmp")):
                    f.unlink()
    for name in (MANIFEST, "metrics.json", "scenario.toml", *PLOTS):
        (out / name).unlink(missing_ok=True)


# -- checkpoints ----------------------------------------------------------------------------


def save_checkpoint(out: Path, sim: Simulation) -> dict[str, Any]:
    """Write the full state (RNG included) atomically; return its manifest entry."""
    return ckpt.save(out, sim)


def load_checkpoint(out: Path, entry: dict[str, Any] | str, sim: Simulation) -> None:
    """Restore ``sim``'s state and RNG from a checkpoint (no pickle is ever loaded)."""
    ckpt.load(out, {"file": entry} if isinstance(entry, str) else entry, sim)


# -- signals --------------------------------------------------------------------------------


class _Stop:
    """SIGINT/SIGTERM handlers for the duration of a run: the first sets a flag (the loop
    commits and stops), the second raises KeyboardInterrupt at once."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, _frame: Any) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt
        self.signum = signum

    def __enter__(self) -> _Stop:
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                self._previous[sig] = signal.signal(sig, self._handle)
            except ValueError:  # not in the main thread: the signals are not ours to catch
                break
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)


# -- the loop -------------------------------------------------------------------------------


class _BandCache:
    """The formations in force of ``sim.model``, computed once per model object (a ``set``
    event replaces the model; r* needs a root find): the first group's (ring_radius, d_c,
    band_x, band_y) for ``reference/`` and every group's formation columns for ``groups/``."""

    def __init__(self) -> None:
        self._model: object | None = None
        self._band: tuple[float, float, float, float] = (np.nan,) * 4
        self._groups: list[dict[str, Any]] = []

    def __call__(self, model: engine.Model) -> tuple[float, float, float, float]:
        if model is not self._model:
            self._band = band_axes(model.formation)
            self._groups = [band_columns(g.formation) for g in model.groups]
            self._model = model
        return self._band

    def groups(self, model: engine.Model) -> list[dict[str, Any]]:
        """Each group's formation columns (:func:`swarmfield.metrics.band_columns`)."""
        self(model)
        return self._groups


def _record(
    rec: Recorder,
    sim: Simulation,
    state: SwarmState,
    diag: engine.Diagnostics,
    band: _BandCache | None = None,
) -> None:
    model = sim.model
    band = band or _BandCache()
    sp = model.sensing
    center_est, leader = None, None
    if sp is not None and sp.estimated and state.est is not None:
        center_est = state.est[:, : model.dim]
        k = leader_id(sp, state.ids, state.alive)
        leader = None if k < 0 else k
    t = engine.time_of(model, state)
    ref = model.reference.at(t)
    cols = model.columns
    rec.frame(
        step=state.step,
        t=t,
        ids=state.ids,
        alive=state.alive,
        positions=state.positions,
        headings=state.x[:, cols.index("heading")],
        speeds=state.x[:, cols.index("speed")],
        nearest=diag.nearest,
        clearance=diag.clearance,
        center=ref.center,
        heading=ref.heading,
        attract=ref.attract,
        avoid_distance=diag.distance,
        band=band(model),
        group=state.group,
        group_distances=diag.distances,
        group_bands=band.groups(model),
        center_est=center_est,
        leader=leader,
    )


def _estimated(sim: Simulation) -> bool:
    """True when the run's robots estimate the centre (trajectory/ records the estimates)."""
    sp = sim.model.sensing
    return sp is not None and sp.estimated


def _committed(out: Path, rec: Recorder) -> str:
    m = rec.manifest
    entries = m["datasets"]["trajectory"]
    upto = f" up to t = {entries[-1]['t_last']:.6g} s" if entries else ""
    return f"the {m['frames']} frames committed{upto} are intact in {out}"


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
    """Run a scenario to ``out`` and return its Result.

    Without ``out`` the run goes to a temporary directory that lives as long as the returned
    Result: it is removed when the Result is garbage-collected or Python exits, so nothing is
    left behind (``result.save(DIR)`` keeps a copy). ``out`` must be empty or new unless
    ``force`` (which replaces a previous run's files there).

    With ``resume=True``, ``out`` must hold an interrupted run; it continues from its last
    checkpoint and produces the same trajectory, bit for bit, as an uninterrupted run.
    SIGINT commits the current chunk, writes metrics for what ran and raises
    :class:`RunInterrupted`.

    Raises
    ------
    ScenarioError
        Invalid scenario or override, or an unusable ``out`` (:class:`OutputDirError`);
        raised before anything is written.
    NonFiniteStateError
        The state became NaN or infinite; committed frames and metrics for them are kept.
    DiskFullError
        No space left; every chunk committed before is intact (``resume=True`` continues).
    """
    if out is None:
        if resume:
            raise ScenarioError("resume: needs the run directory to continue (out)")
        return _run_temporary(scenario, overrides=overrides, plots=plots, progress=progress)
    out = Path(out)
    if resume:
        if scenario is not None or overrides:
            raise ScenarioError("resume: takes no scenario or overrides; it reuses the run's")
        sim, manifest = _resume(out)
        if manifest.get("complete"):
            result = Result(out)
            if not (out / "metrics.json").is_file():  # stopped between commit and metrics
                result.write_metrics(extra={"complete": True})
            if plots and not all((out / p).is_file() for p in PLOTS):
                result.write_plots()
            return result
    else:
        sc = load_scenario(scenario, overrides=overrides)
        sim = Simulation(sc)  # builds the model: every check runs before the disk is touched
        prepare_out_dir(out, force=force)
        manifest = new_manifest(center_est=_estimated(sim))
        atomic_write_json(out / MANIFEST, manifest)
        atomic_write_text(out / "scenario.toml", tomli_w.dumps(sim.scenario.to_dict()))
    sc = sim.scenario
    rec = Recorder(
        out,
        chunk_frames=sc.record.chunk_frames,
        checkpoint=lambda: save_checkpoint(out, sim),
        manifest=manifest,
        dim=sim.model.dim,
        group_names=sim.model.group_names,
        center_est=_estimated(sim),
    )
    started = time.perf_counter()
    with _Stop() as stop:
        try:
            failure = _loop(sim, rec, stop, progress)
            done = failure is None and stop.signum is None
            rec.close(complete=done)
            result = Result(out)
            status = "complete" if done else ("error" if failure else "interrupted")
            extra: dict[str, Any] = {
                "wall_time_s": time.perf_counter() - started,
                "complete": done,
                "status": status,
            }
            if failure is not None:
                extra["error"] = str(failure)
            if rec.manifest["frames"]:
                try:
                    result.write_outputs(extra=extra, plots=plots)
                except DiskFullError:
                    raise
                except Exception:
                    if done:
                        raise
                    # Metrics of a partial run are a courtesy; the stop reason matters more.
                    (out / "metrics.json").unlink(missing_ok=True)
        except DiskFullError as exc:
            raise DiskFullError(
                f"{exc.message}; {_committed(out, rec)}; free space, then "
                f"`swarmfield run --resume {out}`",
                exc.filename,
            ) from exc
    if failure is not None:
        err = NonFiniteStateError(f"{failure}; run stopped, {_committed(out, rec)}")
        err.result = result  # type: ignore[attr-defined]
        raise err from failure
    if stop.signum is not None:
        raise RunInterrupted(result, stop.signum)
    return result


def _run_temporary(
    scenario: Scenario | str | Path | dict[str, Any] | None,
    *,
    overrides: tuple[str, ...] | list[str],
    plots: bool,
    progress: Callable[[float, float], None] | None,
) -> Result:
    """:func:`run` into a temporary directory owned by the returned Result (see ``run``)."""
    import shutil
    import tempfile
    import weakref

    tmp = tempfile.mkdtemp(prefix="swarmfield-")

    def own(result: Result) -> Result:
        weakref.finalize(result, shutil.rmtree, tmp, ignore_errors=True)
        return result

    try:
        return own(run(scenario, tmp, overrides=overrides, plots=plots, progress=progress))
    except (RunInterrupted, NonFiniteStateError) as exc:
        own(exc.result)  # type: ignore[attr-defined]
        raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _loop(
    sim: Simulation,
    rec: Recorder,
    stop: _Stop,
    progress: Callable[[float, float], None] | None,
) -> NonFiniteStateError | None:
    """Step to the end (or until a signal), recording every stride-th state once."""
    sc = sim.scenario
    stride = sc.record_stride
    total = sc.steps
    band = _BandCache()
    try:
        while sim.state.step < total and stop.signum is None:
            sim.apply_due_events()
            state = sim.state
            k = state.step
            if k % stride == 0 and rec.wants(k):
                diag = sim.advance()  # one step: its diagnostics belong to the recorded state
                _record(rec, sim, state, diag, band)
            else:
                # Up to the next recorded frame or event, in one (compiled) call.
                until = min((k // stride + 1) * stride, total)
                ev = sim.next_event_step()
                if ev is not None and ev > k:
                    until = min(until, ev)
                sim.advance_many(until - k)
            if progress is not None:
                progress(sim.t, total * sc.dt)
        end = sim.state.step
        if stop.signum is None and end % stride == 0 and rec.wants(end):
            diag = sim.diagnose()
            _record(rec, sim, sim.state, diag, band)
    except NonFiniteStateError as exc:
        # The state before the failed step is finite: record it if it is due, so that the
        # recording runs up to the last finite state.
        end = sim.state.step
        if end % stride == 0 and rec.wants(end):
            with np.errstate(all="ignore"):
                diag = sim.diagnose()
            _record(rec, sim, sim.state, diag, band)
        return exc
    return None


def _resume(out: Path) -> tuple[Simulation, dict[str, Any]]:
    """The Simulation restored from ``out``'s checkpoint and the manifest to continue.

    Everything is checked (manifest, checksums, scenario, checkpoint) before anything in
    ``out`` is deleted, so a refusal leaves the directory exactly as it was.
    """
    try:
        manifest = read_manifest(out)
    except ManifestError as exc:
        raise OutputDirError(f"--resume {out}: {exc}") from None
    if manifest is None:
        raise OutputDirError(f"--resume {out}: not a swarmfield run (no manifest.json)")
    if not (out / "scenario.toml").is_file():
        raise OutputDirError(
            f"--resume {out}: the run stopped before it wrote scenario.toml; nothing to resume, "
            "run it again with --out"
        )
    problems = verify(out)
    if problems:
        raise OutputDirError(
            f"--resume {out}: {problems[0]}; the run directory was changed outside swarmfield"
        )
    sim = Simulation(out / "scenario.toml")
    named = {e["file"] for entries in manifest["datasets"].values() for e in entries}
    ck = manifest.get("checkpoint")
    complete = bool(manifest.get("complete"))
    if not complete:
        if ck is None and named:
            chunks = len(manifest["datasets"].get("trajectory", []))
            raise OutputDirError(
                f"--resume {out}: {chunks} chunks are committed but no checkpoint "
                "is named in manifest.json; the run directory was changed outside swarmfield"
            )
        if ck is not None:
            try:
                load_checkpoint(out, ck, sim)
            except ckpt.CheckpointError as exc:
                raise OutputDirError(f"--resume {out}: {exc}") from None
    # Checked: now drop what the manifest does not name.
    for sub in ("trajectory", "reference", "groups"):
        d = out / sub
        if d.is_dir():
            for f in d.iterdir():
                if f.is_file() and f"{sub}/{f.name}" not in named:
                    f.unlink()
    ckpt.prune(out, keep=None if ck is None else ck["file"])
    if complete:
        return sim, manifest
    (out / "metrics.json").unlink(missing_ok=True)
    if ck is None:
        # Nothing committed yet: start over, same scenario.
        return sim, new_manifest(center_est=_estimated(sim))
    return sim, manifest
