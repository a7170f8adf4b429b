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
    err.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def _guard(fn):
    """Turn library errors into one-line messages with exit status 2."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        from swarmfield.scenario.load import ScenarioError

        try:
            return fn(*args, **kwargs)
        except typer.Exit:
            raise
        except (ScenarioError, FileNotFoundError, NotADirectoryError) as exc:
            if _state["debug"]:
                raise
            _fail(str(exc).splitlines()[0] if str(exc) else exc.__class__.__name__)
        except OSError as exc:
            if _state["debug"]:
                raise
            _fail(f"{exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), code=1)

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
        if scenario is not None or set_ or duration is not None or seed is not None:
            _fail("--resume takes no scenario, --set, --duration or --seed: it reuses the run's")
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
        err.print(f"interrupted: committed frames and metrics are in {exc.result.run_dir}")
        raise typer.Exit(130) from None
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
        out.print(f"[bold]{name:28s}[/] {preset_summary(name)}", highlight=False)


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
    out.print(f"{file}: ok ({sc.swarm.n} robots, {sc.steps} steps of {sc.dt} s, mode {sc.mode})")


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)


if __name__ == "__main__":
    main()
