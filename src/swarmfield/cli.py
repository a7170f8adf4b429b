"""The ``swarmfield`` command: a thin launcher, one subcommand per library function.

Usage errors (an unknown option, a bad number, a missing argument) and scenario errors exit
with status 2 and one plain line on stderr, ``error: ...`` (``--debug`` shows the traceback);
warnings from swarmfield (e.g. an infeasible scenario) print as one line ``warning: ...``.
Ctrl-C during ``run`` commits what ran and exits 130. ``run`` shows a progress bar only when
both stdout and stderr are terminals (never in a pipe, a log or CI), and not with ``--quiet``.

Subcommands defined in other modules add themselves with one ``register(app)`` call each, at
the end of this file.
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from typer.core import TyperGroup

from swarmfield import __version__


def _kinds(exc: BaseException) -> set[str]:
    """The class names of ``exc`` and its bases: click's exceptions are matched by name, as
    typer ships its own copy of click in some versions and uses click itself in others."""
    return {c.__name__ for c in type(exc).__mro__}


class _PlainGroup(TyperGroup):
    """The command group, with usage errors as one plain line (status 2) instead of click's
    usage block and rich's boxed panel, and swarmfield's warnings as ``warning: ...`` lines."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        with plain_warnings():
            try:
                rv = super().main(
                    args=args,
                    prog_name=prog_name or "swarmfield",
                    complete_var=complete_var,
                    standalone_mode=False,
                    **extra,
                )
            except Exception as exc:
                kinds = _kinds(exc)
                if "NoArgsIsHelpError" in kinds:
                    ctx = getattr(exc, "ctx", None)
                    typer.echo(ctx.get_help() if ctx is not None else "")
                    rv = 2
                elif "UsageError" in kinds:
                    _line("error", usage_message(exc))
                    rv = int(getattr(exc, "exit_code", 2))
                elif "ClickException" in kinds:
                    _line("error", exc.format_message())  # type: ignore[attr-defined]
                    rv = int(getattr(exc, "exit_code", 1))
                elif "Abort" in kinds:
                    _line("error", "aborted")
                    rv = 1
                else:
                    raise
        code = rv if isinstance(rv, int) else 0
        if not standalone_mode:
            return code
        sys.exit(code)


app = typer.Typer(
    name="swarmfield",
    help="Swarm formation control with bivariate-normal potential fields (Barnes et al.).",
    cls=_PlainGroup,
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
out = Console()
err = Console(stderr=True)

_state = {"debug": False}


def _line(kind: str, message: str) -> None:
    """``kind: message`` as one plain line on stderr, whatever the message holds."""
    text = " ".join(str(message).split()) or kind
    err.print(f"{kind}: {text}", markup=False, highlight=False, soft_wrap=True)


#: What a bad number is, by pydantic's error type (typer validates options with pydantic).
_NOT = {"float_parsing": "not a number", "int_parsing": "not an integer"}


def usage_message(exc: Any) -> str:
    """One line for a usage error, naming the option or argument and where help is.

    Unknown options get no "did you mean": the closest name by spelling is often not the
    option meant (``--count`` is not ``--out``)."""
    ctx = getattr(exc, "ctx", None)
    hint = f" (see `{ctx.command_path if ctx is not None else 'swarmfield'} --help`)"
    kinds = _kinds(exc)
    if "NoSuchOption" in kinds:
        return f"no such option: {exc.option_name}{hint}"
    param = getattr(exc, "param", None)
    if "BadParameter" in kinds and "MissingParameter" not in kinds and param is not None:
        name = param.opts[0] if getattr(param, "opts", None) else param.human_readable_name
        cause = exc.__cause__
        errors = cause.errors() if hasattr(cause, "errors") else []
        if errors and "input" in errors[0]:
            what = _NOT.get(errors[0].get("type", ""), str(errors[0].get("msg", "")).lower())
            return f"{name} {errors[0]['input']!r}: {what}{hint}"
        return f"{name}: {exc.message}{hint}"
    text = exc.format_message().rstrip(".")
    return f"{text[:1].lower()}{text[1:]}{hint}"


def _is_ours(category: type[Warning], filename: str) -> bool:
    """A warning of swarmfield's own (its class, or raised from its code)."""
    import swarmfield

    root = str(Path(swarmfield.__file__).parent)
    return getattr(category, "__module__", "").startswith("swarmfield") or str(filename).startswith(
        root
    )


@contextmanager
def plain_warnings() -> Iterator[None]:
    """Show swarmfield's warnings as one line ``warning: <message>`` on stderr (no file:line,
    no source line); other warnings as Python shows them."""
    previous = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if _is_ours(category, filename):
            _line("warning", str(message))
        else:
            previous(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = previous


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


def _version(value: bool) -> None:
    if value:
        out.print(f"swarmfield {__version__}", highlight=False)
        raise typer.Exit()


@app.callback()
def _main(
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks for errors.")] = False,
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    _state["debug"] = debug


def _interactive() -> bool:
    """True when both stdout and stderr are terminals (a person is watching)."""
    try:
        return sys.stdout.isatty() and sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


class RunProgress:
    """A rich progress bar for ``run``: simulated time, speed (× real time) and ETA.

    Use as a context manager; the instance is the ``progress(t_now_s, t_total_s)`` callback
    of :func:`swarmfield.run.run`. The speed is simulated seconds per wall-clock second since
    the first call (``clock`` gives the wall time, s); the bar redraws 10 times a second and
    disappears when the run ends.
    """

    def __init__(self, label: str, console: Console | None = None, clock=time.perf_counter) -> None:
        from rich.progress import BarColumn, Progress, TextColumn

        self._progress = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.fields[sim]}"),
            TextColumn("{task.fields[rate]}"),
            TextColumn("{task.fields[eta]}"),
            console=console or Console(stderr=True),
            transient=True,
            refresh_per_second=10,
        )
        self._id = self._progress.add_task(label, total=None, sim="", rate="", eta="")
        self._clock = clock
        self._start: tuple[float, float] | None = None

    @property
    def task(self) -> Any:
        """The rich Task (``completed``, ``total`` and the text ``fields``)."""
        return self._progress.tasks[0]

    def __enter__(self) -> RunProgress:
        self._progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._progress.stop()

    def __call__(self, t: float, total: float) -> None:
        self._progress.update(self._id, completed=t, total=total, **self.fields(t, total))

    def fields(self, t: float, total: float) -> dict[str, str]:
        """The texts beside the bar at simulated time ``t`` of ``total`` (s)."""
        now = self._clock()
        if self._start is None:
            self._start = (now, t)
        wall, done = now - self._start[0], t - self._start[1]
        if t >= total:
            return {"sim": f"{total:,.1f} s simulated", "rate": "", "eta": "writing results"}
        if not (wall > 0.2 and done > 0):
            speed, eta = "", "ETA …"
        else:
            rate = done / wall
            speed = f"× {rate:,.1f} real time" if rate < 100 else f"× {rate:,.0f} real time"
            eta = f"ETA {_clock(max(total - t, 0.0) / rate)}"
        return {"sim": f"{t:,.1f} / {total:,.1f} s simulated", "rate": speed, "eta": eta}


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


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
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="No progress bar (there is none in a pipe).")
    ] = False,
) -> None:
    """Run a scenario and write its trajectory, metrics and plots.

    On a terminal a progress bar shows the simulated time, the speed (× real time) and the
    time left; in a pipe, a log or with --quiet there is none."""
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
    bar = RunProgress(sc_name or str(target)) if _interactive() and not quiet else None
    try:
        with bar if bar is not None else _nothing():
            if resume is not None:
                result = run_scenario(out=target, resume=True, plots=plots, progress=bar)
            else:
                result = run_scenario(sc, target, force=force, plots=plots, progress=bar)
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
    from rich.markup import escape

    name = escape(sc_name or result.scenario.name)
    out.print(
        f"[bold]{name}[/]: wrote {escape(str(result.run_dir))} in {wall:.1f} s",
        highlight=False,
        soft_wrap=True,
    )
    for key in (
        "final_ring_radius_mean_ft",
        "final_ring_radius_std_ft",
        "min_separation_ft",
        "final_angular_gap_min_deg",
        "final_angular_gap_max_deg",
    ):
        if key in m and m[key] is not None:
            out.print(f"  {key} = {m[key]:.3f}", soft_wrap=True)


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


@contextmanager
def _nothing() -> Iterator[None]:
    yield


def _run_dir(path: Path) -> None:
    """Fail (status 2) unless ``path`` holds a run's datasets."""
    if not path.is_dir():
        _fail(f"{path}: no such directory")
    missing = [d for d in ("trajectory", "reference") if not (path / d).is_dir()]
    if missing:
        _fail(f"{path}: not a swarmfield run directory (no {' or '.join(missing)}/)")


@app.command()
@_guard
def animate(
    run_dir: Annotated[Path, typer.Argument(help="A run directory (swarmfield run --out DIR).")],
    fmt: Annotated[
        str | None, typer.Option("--format", "-f", help="gif or mp4 (default: from --out).")
    ] = None,
    fps: Annotated[float, typer.Option(help="Frames per second.")] = 20.0,
    trail: Annotated[
        float, typer.Option(help="Trail length (s of simulated time); 0: none.")
    ] = 5.0,
    frames: Annotated[
        int, typer.Option(help="At most this many frames, spread over the run.")
    ] = 300,
    dpi: Annotated[float, typer.Option(help="Resolution (the figure is 6.4 in wide).")] = 100.0,
    out_file: Annotated[
        Path | None, typer.Option("--out", "-o", help="File to write (default: DIR/animation.FMT).")
    ] = None,
) -> None:
    """Animate a run to a GIF or an MP4 (headless; the MP4 uses the ffmpeg of imageio-ffmpeg)."""
    from swarmfield.viz.animate import MAX_FRAMES
    from swarmfield.viz.animate import animate as make_animation

    _run_dir(run_dir)
    suffix = out_file.suffix.lower().lstrip(".") if out_file is not None else ""
    if fmt is not None and fmt not in ("gif", "mp4"):
        _fail(f"--format {fmt!r}: allowed: gif, mp4")
    if fmt is not None and suffix in ("gif", "mp4") and suffix != fmt:
        _fail(f"--out {out_file}: a .{suffix} file, but --format is {fmt}")
    fmt = fmt or (suffix if suffix in ("gif", "mp4") else "gif")
    if not (0 < fps <= 120):
        _fail(f"--fps {fps:g}: must be > 0 and <= 120")
    if not (0 <= trail < float("inf")):
        _fail(f"--trail {trail:g}: must be a finite time >= 0 s")
    if not (1 <= frames <= 10 * MAX_FRAMES):
        _fail(f"--frames {frames}: must be from 1 to {10 * MAX_FRAMES}")
    if not (20 <= dpi <= 400):
        _fail(f"--dpi {dpi:g}: must be from 20 to 400")
    if out_file is not None and not out_file.parent.is_dir():
        _fail(f"--out {out_file}: directory {out_file.parent} does not exist")
    started = time.perf_counter()
    path = make_animation(
        run_dir,
        out_file,
        fmt=fmt,
        fps=fps,
        trail=trail,
        max_frames=frames,
        dpi=dpi,  # type: ignore[arg-type]
    )
    size = path.stat().st_size / 1024
    wall = time.perf_counter() - started
    out.print(f"wrote {path} ({size:,.0f} KB) in {wall:.1f} s", highlight=False, soft_wrap=True)


@app.command()
@_guard
def view(
    run_dir: Annotated[Path, typer.Argument(help="A run directory (swarmfield run --out DIR).")],
    out_file: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="HTML file to write (default: DIR/viewer.html)."),
    ] = None,
) -> None:
    """Write an interactive replay of a run: one self-contained HTML file (works offline)."""
    from swarmfield.viewer import write_viewer

    _run_dir(run_dir)
    if out_file is not None and not out_file.parent.is_dir():
        _fail(f"--out {out_file}: directory {out_file.parent} does not exist")
    started = time.perf_counter()
    path = write_viewer(run_dir, out_file)
    size = path.stat().st_size / 1024
    wall = time.perf_counter() - started
    out.print(
        f"wrote {path} ({size:,.0f} KB) in {wall:.1f} s; open it in a browser",
        highlight=False,
        soft_wrap=True,
    )


# Subcommands defined in other modules: one `register(app)` call each (``guard=_guard`` gives
# them the one-line errors above).
from swarmfield.sweep.cli import register as register_sweep  # noqa: E402

register_sweep(app, guard=_guard)


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(130)


if __name__ == "__main__":
    main()
