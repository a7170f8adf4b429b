"""The ``swarmfield`` command: a thin launcher, one subcommand per library function.

Usage and scenario errors exit with status 2 and one line on stderr (``--debug`` shows the
traceback); Ctrl-C during ``run`` commits what ran and exits 130.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

app = typer.Typer(
    name="swarmfield",
    help="Swarm formation control with bivariate-normal potential fields (Barnes et al.).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
out = Console()
err = Console(stderr=True)

_state = {"debug": False}


def _fail(message: str, code: int = 2) -> None:
    from rich.markup import escape

    line = " ".join(str(message).split()) or "failed"  # one line, whatever the message holds
    err.print(f"[bold red]error:[/] {escape(line)}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def _guard(fn):
    """Turn library errors into one-line messages: status 2 for bad input (scenario, options,
    output directory), 1 for a run that failed (non-finite state, full disk, other OS errors),
    130 for Ctrl-C. ``--debug`` re-raises instead, so the traceback shows."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from swarmfield.record.atomic import DiskFullError
        from swarmfield.scenario.load import ScenarioError
        from swarmfield.simulation import NonFiniteStateError

        try:
            return fn(*args, **kwargs)
        except typer.Exit:
            raise
        except Exception as exc:
            if _state["debug"]:
                raise
            if isinstance(exc, ScenarioError):
                _fail(str(exc) or exc.__class__.__name__)
            if isinstance(exc, DiskFullError | NonFiniteStateError):
                _fail(str(exc), code=1)
            if isinstance(exc, OSError):
                what = exc.strerror or str(exc) or exc.__class__.__name__
                _fail(f"{what}: {exc.filename}" if exc.filename else what, code=1)
            raise
        except KeyboardInterrupt:
            if _state["debug"]:
                raise
            err.print("interrupted", highlight=False)
            raise typer.Exit(130) from None

    return wrapper


@app.callback()
def _main(
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks for errors.")] = False,
) -> None:
    _state["debug"] = debug


@app.command()
@_guard
def run(
    scenario: Annotated[
        str | None, typer.Argument(help="Preset name or scenario file (default: paper-circle).")
    ] = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", "-o", help="Run directory (default: runs/NAME-TIME).")
    ] = None,
    duration: Annotated[float | None, typer.Option(help="Override duration (s).")] = None,
    seed: Annotated[int | None, typer.Option(help="Override the random seed.")] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="Override a scenario key, e.g. --set formation.d_c=15."),
    ] = None,
    force: Annotated[bool, typer.Option(help="Write into a non-empty directory.")] = False,
    resume: Annotated[
        Path | None, typer.Option(help="Continue the interrupted run in this directory.")
    ] = None,
    plots: Annotated[bool, typer.Option(help="Write the plots.")] = True,
) -> None:
    """Run a scenario and write its trajectory, metrics and plots."""
    from swarmfield.run import RunInterrupted
    from swarmfield.run import run as run_scenario
    from swarmfield.scenario.load import load_scenario

    started = time.perf_counter()
    if resume is not None:
        given = [
            name
            for name, value in (
                ("a scenario", scenario is not None),
                ("--set", bool(set_)),
                ("--duration", duration is not None),
                ("--seed", seed is not None),
                ("--out", out_dir is not None),
                ("--force", force),
            )
            if value
        ]
        if given:
            _fail(f"--resume takes no {', '.join(given)}: it continues the run in {resume} as is")
        target = resume
        sc_name = None
    else:
        overrides = list(set_ or [])
        if duration is not None:
            overrides.append(f"duration={duration!r}")
        if seed is not None:
            overrides.append(f"seed={seed}")
        sc = load_scenario(scenario, overrides=overrides)
        sc_name = sc.name
        target = out_dir or Path("runs") / f"{sc.name}-{time.strftime('%Y%m%d-%H%M%S')}"
    try:
        if resume is not None:
            result = run_scenario(out=target, resume=True, plots=plots)
        else:
            result = run_scenario(sc, target, force=force, plots=plots)
    except RunInterrupted as exc:
        d = exc.result.run_dir
        err.print(
            f"interrupted: the committed frames and their metrics are in {d}; "
            f"continue with `swarmfield run --resume {d}`",
            highlight=False,
            soft_wrap=True,
            markup=False,
        )
        raise typer.Exit(exc.exit_status) from None
    m = result.metrics
    wall = time.perf_counter() - started
    out.print(f"[bold]{sc_name or result.scenario.name}[/]: wrote {result.run_dir} in {wall:.1f} s")
    for key in (
        "final_ring_radius_mean_ft",
        "final_ring_radius_std_ft",
        "min_separation_ft",
        "final_angular_gap_min_deg",
        "final_angular_gap_max_deg",
    ):
        if key in m and m[key] is not None:
            out.print(f"  {key} = {m[key]:.3f}")


@app.command()
@_guard
def presets() -> None:
    """List the shipped presets, one line each."""
    from swarmfield.scenario.load import preset_names, preset_summary

    for name in preset_names():
        out.print(f"[bold]{name:28s}[/] {preset_summary(name)}", highlight=False, soft_wrap=True)


@app.command()
@_guard
def validate(
    file: Annotated[str, typer.Argument(help="Scenario file (or preset name) to check.")],
    set_: Annotated[list[str] | None, typer.Option("--set", help="Override a key.")] = None,
) -> None:
    """Check a scenario file without running it."""
    from swarmfield.scenario.build import build_model
    from swarmfield.scenario.load import load_scenario

    sc = load_scenario(file, overrides=list(set_ or []))
    build_model(sc)
    out.print(
        f"{file}: ok ({sc.swarm.n} robots, {sc.steps} steps of {sc.dt} s, mode {sc.mode})",
        soft_wrap=True,
    )


@app.command()
@_guard
def field(
    scenario: Annotated[str, typer.Argument(help="Preset name or scenario file.")],
    out_file: Annotated[Path, typer.Option("--out", "-o", help="Image to write (.png).")],
    t: Annotated[float, typer.Option("--t", help="Time (s) of the reference (centre).")] = 0.0,
    term: Annotated[
        str,
        typer.Option(help="total, or one term: out, perp, in, robots, obstacles, attract."),
    ] = "total",
    grid: Annotated[int, typer.Option(help="Grid points per side.")] = 25,
    style: Annotated[str, typer.Option(help="quiver or stream.")] = "quiver",
    robots: Annotated[
        bool, typer.Option(help="Avoid (and draw) the scenario's robots at t = 0.")
    ] = True,
    set_: Annotated[list[str] | None, typer.Option("--set", help="Override a key.")] = None,
) -> None:
    """Draw the vector field of a scenario (Fig. 1): the sum (15)/(16) or one term.

    The field is evaluated on a grid of probe robots at the reference of time --t; the
    robot-robot term uses the scenario's initial robots (--no-robots leaves them out)."""
    from swarmfield.scenario.load import load_scenario
    from swarmfield.viz.fieldplot import check_term, plot_scenario_field

    try:
        check_term(term)
    except ValueError as exc:
        _fail(f"--term: {exc}")
    if style not in ("quiver", "stream"):
        _fail(f"--style {style!r}: allowed: quiver, stream")
    if not (2 <= grid <= 200):
        _fail(f"--grid {grid}: must be from 2 to 200")
    if not (t >= 0 and t < float("inf")):
        _fail(f"--t {t}: must be a finite time >= 0 s")
    if out_file.suffix.lower() != ".png":
        _fail(f"--out {out_file}: must name a .png file")
    if not out_file.parent.is_dir():
        _fail(f"--out {out_file}: directory {out_file.parent} does not exist")
    sc = load_scenario(scenario, overrides=list(set_ or []))
    res = plot_scenario_field(sc, t=t, term=term, n=grid, style=style, robots=robots)  # type: ignore[arg-type]
    from swarmfield.record.atomic import atomic_write

    atomic_write(out_file, lambda p: res.figure.savefig(p, dpi=100, format="png"))
    out.print(f"{sc.name}: wrote {out_file} ({term} at t = {t:g} s)", highlight=False)


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)


if __name__ == "__main__":
    main()
