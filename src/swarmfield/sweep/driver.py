"""The Dask driver: a plan of runs submitted to a cluster, rows committed as they finish.

:func:`run_plan` submits the runs a directory does not yet hold (a bounded window of tasks at
a time, so a sweep of millions of runs never floods the scheduler), commits each batch of
finished rows as one chunk (:class:`~swarmfield.sweep.store.RowStore`) and rewrites
``results.parquet`` as it goes and at the end. Rerunning the same plan into the same directory
skips every committed row. A task whose worker keeps dying
(:class:`distributed.KilledWorker`) becomes an ``error`` row.

:func:`run_sweep` is a sweep file's plan (``[[axes]]`` × ``seeds``) run this way.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from swarmfield.sweep.cluster import thread_count
from swarmfield.sweep.seeds import run_seeds
from swarmfield.sweep.spec import SweepSpec, base_data, spec_and_dir, sweep_points
from swarmfield.sweep.store import RESULTS, RowStore
from swarmfield.sweep.task import (
    ID_COLUMNS,
    STATUS_COLUMNS,
    RunConfig,
    one_line,
    run_key,
    run_one,
)

#: Seconds between rewrites of results.parquet while a sweep runs (the chunks are the truth).
RESULTS_EVERY_S = 10.0
#: Progress callback: (finished runs, all runs, error rows).
Progress = Callable[[int, int, int], None]


class SweepError(RuntimeError):
    """The cluster stopped running the sweep (its committed rows are intact; rerun it)."""


@dataclass(frozen=True)
class Run:
    """One run of a plan: its place (run, point, replicate), values, seed and key."""

    run: int
    point: int
    replicate: int
    values: Mapping[str, Any]
    seed: int
    key: str


@dataclass(frozen=True)
class Plan:
    """What to run: a scenario (base with ``[set]``), points over ``keys``, seeds per point.

    Attributes
    ----------
    kind : "sweep", "sensitivity", … (a directory holds one kind).
    scenario : the scenario data every run starts from.
    keys : the varied key paths (the value columns of the rows).
    points : one dict per point (key path → value).
    seeds, seed, seed_per_point : see :class:`~swarmfield.sweep.spec.SweepSpec`.
    spec : the file's keys, recorded in ``sweep.json``.
    """

    kind: str
    scenario: Mapping[str, Any]
    keys: Sequence[str]
    points: Sequence[Mapping[str, Any]]
    seeds: int | list[int] = 1
    seed: int = 0
    seed_per_point: bool = False
    spec: Mapping[str, Any] = field(default_factory=dict)

    def runs(self) -> list[Run]:
        """Every run, point-major (all seeds of point 0 first)."""
        shared = run_seeds(self.seeds, self.seed)
        out = []
        for p, values in enumerate(self.points):
            seeds = run_seeds(self.seeds, self.seed, p) if self.seed_per_point else shared
            for k, s in enumerate(seeds):
                out.append(Run(len(out), p, k, dict(values), s, run_key(values, s)))
        return out

    def context(self) -> dict[str, Any]:
        """What every row depends on beyond its values and seed."""
        return {"kind": self.kind, "scenario": dict(self.scenario)}


@dataclass(frozen=True)
class Outcome:
    """What :func:`run_plan` did: the results, and how many runs it ran and skipped."""

    results: pd.DataFrame
    path: Path
    ran: int
    skipped: int
    errors: int
    wall_time_s: float


def _error_row(r: Run, message: str) -> dict[str, Any]:
    return {"run_key": r.key, **dict(r.values), "seed": r.seed, "status": "error", "error": message}


def row_of(fut: Any, r: Run) -> dict[str, Any]:
    """The row a finished future gives: the task's row, or an ``error`` row for a task the
    cluster gave up on."""
    from distributed import KilledWorker

    if fut.status == "finished":
        row = dict(fut.result())
        row["run_key"] = r.key
        return row
    if fut.status == "error":
        exc = fut.exception()
        if isinstance(exc, KilledWorker):
            first = str(exc).split(". ")[0]
            return _error_row(
                r,
                "KilledWorker: every worker that ran it died (distributed's "
                f"allowed-failures); it may crash the process or exhaust memory ({first})",
            )
        return _error_row(r, one_line(exc))
    raise SweepError(
        f"the cluster {fut.status} run {r.run} (lost the scheduler?); the committed rows are "
        "intact: run the same command again to resume"
    )


def ordered_columns(rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> list[str]:
    """Row columns in order: run, point, replicate, the varied keys, seed, status, error,
    wall_time_s, then the rest (metrics) in first-seen order."""
    head = [*ID_COLUMNS, *keys, *STATUS_COLUMNS]
    rest: dict[str, None] = {}
    for r in rows:
        rest.update(dict.fromkeys(k for k in r if k not in head))
    return head + list(rest)


def results_rows(runs: Sequence[Run], done: Mapping[str, Mapping[str, Any]]) -> list[dict]:
    """The committed rows of ``runs`` in plan order, with their run, point and replicate."""
    out = []
    for r in runs:
        row = done.get(r.key)
        if row is not None:
            out.append({**row, "run": r.run, "point": r.point, "replicate": r.replicate})
    return out


def run_plan(
    plan: Plan,
    out: str | Path,
    client: Any,
    *,
    task: Callable[[RunConfig, int], Mapping[str, Any]] = run_one,
    keep_trajectories: bool = False,
    retry_errors: bool = False,
    force: bool = False,
    progress: Progress | None = None,
) -> Outcome:
    """Run ``plan`` on ``client``'s cluster into directory ``out`` (resuming what it holds).

    ``task(config, seed) -> row`` is :func:`~swarmfield.sweep.task.run_one` unless given (it
    must be picklable). ``retry_errors`` runs the ``error`` rows again; ``force`` discards the
    rows of a directory that holds another sweep. Returns the :class:`Outcome`; the results
    are also in ``out/results.parquet``.

    Raises
    ------
    ScenarioError
        ``out`` cannot be used (another sweep in it, not a sweep directory, locked).
    SweepError
        The cluster cancelled the runs (committed rows stay; rerun to resume).
    """
    started = time.perf_counter()
    out = Path(out)
    runs = plan.runs()
    keys = list(plan.keys)
    meta = {"kind": plan.kind, "context": plan.context(), "spec": dict(plan.spec)}
    with RowStore(out) as store:
        store.open({**meta, "runs": len(runs)}, force=force)
        done = store.load()
        unique = list({r.key: r for r in runs}.values())  # a point given twice runs once
        todo = [
            r
            for r in unique
            if r.key not in done or (retry_errors and done[r.key].get("status") == "error")
        ]
        keys_todo = {r.key for r in todo}
        count = {
            "finished": len(unique) - len(todo),
            "errors": sum(
                1
                for r in unique
                if r.key not in keys_todo and done.get(r.key, {}).get("status") == "error"
            ),
        }

        def write_results() -> None:
            rows = results_rows(runs, done)
            columns = ordered_columns(rows, keys)
            store.write_results([{c: row.get(c) for c in columns} for row in rows])

        def commit(rows: list[dict[str, Any]]) -> None:
            store.commit(rows)
            for row in rows:
                done[row["run_key"]] = row
            count["finished"] += len(rows)
            count["errors"] += sum(1 for row in rows if row.get("status") == "error")
            if progress is not None:
                progress(count["finished"], len(unique), count["errors"])

        if progress is not None:
            progress(count["finished"], len(unique), count["errors"])
        try:
            if todo:
                _drive(plan, todo, out, client, task, keep_trajectories, commit, write_results)
        finally:
            write_results()
    df = pd.read_parquet(out / RESULTS)
    return Outcome(
        results=df,
        path=out / RESULTS,
        ran=len(todo),
        skipped=len(unique) - len(todo),
        errors=count["errors"],
        wall_time_s=time.perf_counter() - started,
    )


def _drive(
    plan: Plan,
    todo: Sequence[Run],
    out: Path,
    client: Any,
    task: Callable[[RunConfig, int], Mapping[str, Any]],
    keep: bool,
    commit: Callable[[list[dict[str, Any]]], None],
    write_results: Callable[[], None],
) -> None:
    """Submit ``todo`` in a bounded window and commit each batch of finished rows."""
    from distributed import as_completed

    session = uuid.uuid4().hex[:8]
    pending: dict[str, tuple[Run, Any]] = {}
    todo_iter = iter(todo)
    ac = as_completed()

    def submit_more() -> None:
        window = 2 * thread_count(client) + 2
        while len(pending) < window:
            r = next(todo_iter, None)
            if r is None:
                return
            keep_dir = str((out / "runs" / r.key).resolve()) if keep else None
            config = RunConfig(plan.scenario, r.values, r.key, keep_dir)
            fut = client.submit(
                task, config, r.seed, key=f"swarmfield-run-{r.key}-{session}", pure=False
            )
            pending[fut.key] = (r, fut)
            ac.add(fut)

    submit_more()
    last = time.monotonic()
    try:
        for batch in ac.batches():
            rows = []
            for fut in batch:
                r, _ = pending.pop(fut.key)
                rows.append(row_of(fut, r))
                fut.release()
            commit(rows)
            if time.monotonic() - last > RESULTS_EVERY_S:
                write_results()
                last = time.monotonic()
            submit_more()
    finally:
        if pending:
            client.cancel([f for _, f in pending.values()], force=True)


def sweep_plan(spec: SweepSpec, spec_dir: str | Path = ".") -> Plan:
    """The plan of a sweep file: its points (the axes combined) × ``seeds``."""
    return Plan(
        kind="sweep",
        scenario=base_data(spec, spec_dir),
        keys=[a.key for a in spec.axes],
        points=sweep_points(spec),
        seeds=spec.seeds,
        seed=spec.seed,
        seed_per_point=spec.seed_per_point,
        spec=spec.model_dump(mode="json", by_alias=True),
    )


def run_sweep(
    spec: SweepSpec | str | Path,
    out: str | Path,
    client: Any,
    *,
    spec_dir: str | Path | None = None,
    plot: bool = True,
    **kwargs: Any,
) -> Outcome:
    """Run a sweep file (or a :class:`SweepSpec`) on ``client`` into ``out`` (see
    :func:`run_plan` for the keyword arguments); with ``plot``, also ``out/sweep.png``."""
    spec, spec_dir = spec_and_dir(spec, SweepSpec, spec_dir)
    plan = sweep_plan(spec, spec_dir)
    outcome = run_plan(plan, out, client, **kwargs)
    if plot:
        from swarmfield.sweep.plots import write_sweep_plot

        write_sweep_plot(outcome.results, plan.keys, Path(out) / "sweep.png")
    return outcome
