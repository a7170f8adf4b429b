"""The ``sweep``, ``design``, ``tune`` and ``sensitivity`` commands of ``swarmfield``.

:func:`register` adds them to a typer app. Bad input raises
:class:`~swarmfield.scenario.load.ScenarioError` (one line), which the ``swarmfield`` command
reports as ``error: …`` with exit status 2 (pass its error wrapper as ``guard``). Ctrl-C
keeps every committed row and exits 130; the same command resumes.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console

out = Console()
err = Console(stderr=True)

Scheduler = Annotated[
    str | None,
    typer.Option(
        "--scheduler",
        help="Address (tcp://HOST:8786) or scheduler file (.json) of an existing Dask cluster.",
    ),
]
Workers = Annotated[
    int | None,
    typer.Option("--workers", "-w", help="Processes of the local cluster (default: one per CPU)."),
]
StudyDir = Annotated[
    Path | None, typer.Option("--out", "-o", help="Study directory (default: runs/STEM).")
]
Force = Annotated[
    bool, typer.Option(help="Discard the rows of a directory that holds another study.")
]


def _out_dir(given: Path | None, spec: Path) -> Path:
    return given if given is not None else Path("runs") / spec.stem


@contextlib.contextmanager
def _cluster(scheduler: str | None, workers: int | None) -> Iterator[Any]:
    from swarmfield.sweep.cluster import connect, dashboard_link

    with connect(scheduler, workers) as client:
        link = dashboard_link(client)
        where = scheduler or f"local cluster of {len(client.nthreads())} workers"
        err.print(f"dask: {where}; dashboard: {link or 'none'}", highlight=False, soft_wrap=True)
        yield client


@contextlib.contextmanager
def _progress(label: str) -> Iterator[Callable[[int, int, int], None]]:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    bar = Progress(
        TextColumn(f"[bold]{label}[/]"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[errors]} errors"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err,
        transient=False,
    )
    task = bar.add_task(label, total=None, errors=0)

    def update(done: int, total: int, errors: int) -> None:
        bar.update(task, completed=done, total=total, errors=errors)

    with bar:
        yield update


@contextlib.contextmanager
def _interruptible(where: Path) -> Iterator[None]:
    try:
        yield
    except KeyboardInterrupt:
        err.print(
            f"interrupted: the committed rows are in {where}; run the same command again to resume",
            highlight=False,
            soft_wrap=True,
        )
        raise typer.Exit(130) from None


def sweep(
    spec: Annotated[Path, typer.Argument(help="Sweep file (TOML or YAML).")],
    out_dir: Annotated[
        Path | None, typer.Option("--out", "-o", help="Sweep directory (default: runs/STEM).")
    ] = None,
    scheduler: Scheduler = None,
    workers: Workers = None,
    keep_trajectories: Annotated[
        bool,
        typer.Option(help="Keep each run's directory in DIR/runs/ (a shared disk on a cluster)."),
    ] = False,
    retry_errors: Annotated[bool, typer.Option(help="Run the error rows again.")] = False,
    force: Force = False,
) -> None:
    """Run a base scenario over axes of scenario keys × seeds on a Dask cluster.

    Rows go to DIR/results.parquet as runs finish; the same command resumes."""
    from swarmfield.sweep.driver import run_sweep, sweep_plan
    from swarmfield.sweep.spec import SweepSpec, read_spec

    s = read_spec(spec, SweepSpec)
    target = _out_dir(out_dir, spec)
    n_runs = len(sweep_plan(s, spec.parent).runs())
    started = time.perf_counter()
    with _interruptible(target), _cluster(scheduler, workers) as client:
        with _progress("sweep") as progress:
            res = run_sweep(
                s,
                target,
                client,
                spec_dir=spec.parent,
                keep_trajectories=keep_trajectories,
                retry_errors=retry_errors,
                force=force,
                progress=progress,
            )
    wall = time.perf_counter() - started
    out.print(
        f"[bold]sweep[/]: {n_runs} runs ({res.ran} ran, {res.skipped} already done, "
        f"{res.errors} errors) in {wall:.1f} s -> {res.path}",
        highlight=False,
        soft_wrap=True,
    )
    _print_points(res.results, [a.key for a in s.axes])


def _print_points(df: Any, keys: list[str], limit: int = 30) -> None:
    """Per point: the runs that finished and the mean of a few metrics."""
    from rich.table import Table

    if df.empty:
        return
    shown = [
        m for m in ("time_to_converge_s", "min_separation_ft", "final_band_error_rms_ft") if m in df
    ]
    table = Table(box=None, pad_edge=False)
    for k in [*keys, "ok"]:
        table.add_column(k, justify="right")
    for m in shown:
        table.add_column(f"mean {m}", justify="right")
    for k, (_, g) in enumerate(df.groupby("point", sort=True)):
        if k >= limit:
            out.print(f"… {df['point'].nunique() - limit} more points in results.parquet")
            break
        ok = g[g["status"] == "ok"]
        cells = [str(g[key].iloc[0]) for key in keys] + [f"{len(ok)}/{len(g)}"]
        for m in shown:
            v = ok[m].astype(float).mean() if len(ok) else float("nan")
            cells.append("-" if v != v else f"{v:.3f}")
        table.add_row(*cells)
    out.print(table)


def design(
    spec: Annotated[
        Path | None, typer.Argument(help="Design file (TOML); the options override it.")
    ] = None,
    out_file: Annotated[Path, typer.Option("--out", "-o", help="Scenario file to write.")] = Path(
        "designed.toml"
    ),
    radius: Annotated[float | None, typer.Option(help="Ring radius r* (ft).")] = None,
    band_in: Annotated[float | None, typer.Option(help="ΔR_in (ft): S_in saturates.")] = None,
    band_out: Annotated[float | None, typer.Option(help="ΔR_out (ft): S_out dies out.")] = None,
    band_perp: Annotated[float | None, typer.Option(help="ΔR⊥ (ft): half-width of N⊥.")] = None,
    epsilon: Annotated[float | None, typer.Option(help="Tolerance ε (0 < ε < 0.5).")] = None,
    base: Annotated[str | None, typer.Option(help="Base preset or scenario file.")] = None,
    name: Annotated[str | None, typer.Option(help="Name of the written scenario.")] = None,
) -> None:
    """Write a scenario whose limiting functions follow the closed-form rule
    α = ln((1−ε)/ε)/ΔR (sigmoids), α⊥ = −ln ε/ΔR² (band), ring at the radius asked."""
    from swarmfield.scenario.load import read_file
    from swarmfield.sweep.design import write_design
    from swarmfield.sweep.spec import DesignSpec, validate_spec

    given = {
        "radius": radius,
        "band_in": band_in,
        "band_out": band_out,
        "band_perp": band_perp,
        "epsilon": epsilon,
        "base": base,
        "name": name,
    }
    data: dict[str, Any] = read_file(spec) if spec is not None else {}
    data.update({k: v for k, v in given.items() if v is not None})
    s = validate_spec(data, DesignSpec, where=str(spec) if spec else "design")
    d = write_design(s, out_file, spec.parent if spec is not None else ".")
    out.print(
        f"[bold]design[/]: wrote {out_file}: d_c = {d.d_c:.4f} ft, alpha_in = {d.alpha_in:.4f}, "
        f"alpha_out = {d.alpha_out:.4f}, alpha_perp = {d.alpha_perp:.6f} (ring r* = "
        f"{d.ring_radius:g} ft, eps = {s.epsilon:g})",
        highlight=False,
        soft_wrap=True,
    )


def tune(
    spec: Annotated[Path, typer.Argument(help="Tune file (TOML or YAML).")],
    out_dir: StudyDir = None,
    scheduler: Scheduler = None,
    workers: Workers = None,
    trials: Annotated[int | None, typer.Option(help="Override the file's trials.")] = None,
    force: Force = False,
) -> None:
    """Search scenario keys with optuna for the least objective; write the best scenario,
    the study table and a plot of the search. The same command continues the study."""
    from swarmfield.sweep.spec import TuneSpec, read_spec
    from swarmfield.sweep.tune import run_tune

    s = read_spec(spec, TuneSpec, {"trials": trials})
    target = _out_dir(out_dir, spec)
    with _interruptible(target), _cluster(scheduler, workers) as client:
        with _progress("tune") as progress:
            res = run_tune(s, target, client, spec_dir=spec.parent, force=force, progress=progress)
    out.print(
        f"[bold]tune[/]: {len(res.study)} trials in {res.wall_time_s:.1f} s -> {target}",
        highlight=False,
        soft_wrap=True,
    )
    for label, tr in (("baseline", res.baseline), ("best", res.best)):
        if tr is None:
            continue
        values = ", ".join(f"{p.key} = {tr.get(p.key):.4g}" for p in s.params)
        metrics = ", ".join(
            f"{k.removeprefix('metric.')} = {v:.4g}"
            for k, v in tr.items()
            if k.startswith("metric.") and v is not None
        )
        out.print(
            f"  {label}: objective = {tr['objective']:.4g} ({metrics}) at {values}",
            highlight=False,
            soft_wrap=True,
        )
    if res.best_scenario is not None:
        out.print(f"  best scenario: {res.best_scenario}", highlight=False, soft_wrap=True)
    else:
        out.print("  no feasible trial: see study.parquet (reason)", highlight=False)


def sensitivity(
    spec: Annotated[Path, typer.Argument(help="Sensitivity file (TOML or YAML).")],
    out_dir: StudyDir = None,
    scheduler: Scheduler = None,
    workers: Workers = None,
    samples: Annotated[int | None, typer.Option(help="Override N (a power of 2).")] = None,
    force: Force = False,
) -> None:
    """Sobol' indices (SALib) of metrics with respect to scenario keys, with confidence
    intervals: a table (sobol.parquet) and a bar plot (sobol.png)."""
    from swarmfield.sweep.sensitivity import run_sensitivity
    from swarmfield.sweep.spec import SensitivitySpec, read_spec

    s = read_spec(spec, SensitivitySpec, {"samples": samples})
    target = _out_dir(out_dir, spec)
    with _interruptible(target), _cluster(scheduler, workers) as client:
        with _progress("sobol") as progress:
            res = run_sensitivity(
                s, target, client, spec_dir=spec.parent, force=force, progress=progress
            )
    out.print(
        f"[bold]sensitivity[/]: N = {s.samples}, {res.runs} runs ({res.sweep.ran} ran) in "
        f"{res.wall_time_s:.1f} s -> {target}/sobol.parquet, sobol.png",
        highlight=False,
        soft_wrap=True,
    )
    from rich.table import Table

    table = Table(box=None, pad_edge=False)
    for c in ("metric", "param", "S1", "±", "ST", "± "):
        table.add_column(c, justify="left" if c in ("metric", "param") else "right")
    for _, r in res.indices.iterrows():
        table.add_row(
            r["metric"],
            r["param"],
            f"{r['S1']:.3f}",
            f"{r['S1_conf']:.3f}",
            f"{r['ST']:.3f}",
            f"{r['ST_conf']:.3f}",
        )
    out.print(table)


def register(app: typer.Typer, *, guard: Callable[[Callable], Callable] | None = None) -> None:
    """Add ``sweep``, ``design``, ``tune`` and ``sensitivity`` to ``app``; ``guard`` (the
    main command's error wrapper) wraps each one."""
    wrap = guard or (lambda fn: fn)
    for fn in (sweep, design, tune, sensitivity):
        app.command(fn.__name__)(wrap(fn))
