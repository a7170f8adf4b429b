"""A finished (or interrupted) run, read back from its run directory."""

from __future__ import annotations

import json
import shutil
from functools import cached_property
from pathlib import Path
from typing import Any, NamedTuple

import pandas as pd

from swarmfield.fields.formation import ring_radius
from swarmfield.metrics import FormationSchedule
from swarmfield.record.atomic import atomic_write, atomic_write_json
from swarmfield.record.recorder import read_committed
from swarmfield.scenario.build import build_formation
from swarmfield.scenario.load import load_scenario
from swarmfield.scenario.schema import Scenario


class _Tables(NamedTuple):
    """A run's tables read once, with the per-frame metrics of the swarm and of each group
    (``per``: None with one group)."""

    traj: pd.DataFrame
    ref: pd.DataFrame
    groups: pd.DataFrame
    series: pd.DataFrame
    per: dict[str, pd.DataFrame] | None


class Result:
    """The recording of a run in ``run_dir``: tables, metrics and plots.

    Reads lazily; the trajectory is loaded only when asked for.
    """

    def __init__(self, run_dir: str | Path) -> None:
        self.run_dir = Path(run_dir)

    @cached_property
    def scenario(self) -> Scenario:
        """The resolved scenario of the run (read back without repeating load-time warnings
        such as :class:`swarmfield.FeasibilityWarning`: they were given when it ran)."""
        import warnings

        from swarmfield.scenario.feasibility import FeasibilityWarning

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FeasibilityWarning)
            return load_scenario(self.run_dir / "scenario.toml")

    def trajectory(self) -> pd.DataFrame:
        """One row per robot per recorded instant (sorted by t, then robot)."""
        return _read(self.run_dir / "trajectory", ["t", "robot"])

    def reference(self) -> pd.DataFrame:
        """One row per recorded instant: the formation centre and its heading."""
        return _read(self.run_dir / "reference", ["t"])

    def groups(self) -> pd.DataFrame:
        """One row per group per recorded instant (``groups/``): its live robots, its
        avoidance distance and its formation in force (sorted by t, then group; empty for a
        run written before groups existed)."""
        return _read(self.run_dir / "groups", ["t", "group"])

    def to_pandas(self) -> pd.DataFrame:
        """The trajectory as a DataFrame (same as :meth:`trajectory`)."""
        return self.trajectory()

    @property
    def metrics(self) -> dict[str, Any]:
        """``metrics.json`` as a dict."""
        return json.loads((self.run_dir / "metrics.json").read_text(encoding="utf-8"))

    @cached_property
    def ring_radius(self) -> float:
        """Where S_in = S_out for the run's starting formation (ft); after a ``set`` event
        see :attr:`formation_schedule`."""
        return ring_radius(build_formation(self.scenario))

    @cached_property
    def formation_schedule(self) -> FormationSchedule:
        """The first group's formations in force over the run (the scenario's, then each
        ``set`` event's); ``reference/`` records the same per frame (``ring_radius``, ``d_c``,
        ``band_x``, ``band_y``). Every group's: :attr:`formation_schedules`."""
        from swarmfield.recovery import formation_schedule

        return formation_schedule(self.scenario)

    @property
    def group_names(self) -> tuple[str, ...]:
        """The groups' names, in order ("default" for a plain ``[swarm]``): the values of the
        trajectory's ``group`` column."""
        return self.scenario.swarm.group_names

    @property
    def dim(self) -> int:
        """Spatial dimension of the run (2 or 3)."""
        return int(self.scenario.dim)

    @cached_property
    def formation_schedules(self) -> dict[str, FormationSchedule]:
        """Each group's formations in force over the run, keyed by group name: what every
        metric and plot measures that group's robots against; ``groups/`` records the same
        per frame."""
        from swarmfield.recovery import formation_schedules

        return formation_schedules(self.scenario)

    @property
    def moving(self) -> bool:
        """True when the formation centre follows a path (path-tracking metrics mean
        something); False for a formation circling a fixed point."""
        return self.scenario.path is not None

    @cached_property
    def limits(self):  # -> swarmfield.metrics.VehicleLimits
        """The speed and steering limits of the first group's vehicle model (every group's:
        :attr:`group_limits`)."""
        return next(iter(self.group_limits.values()))

    @cached_property
    def group_limits(self):  # -> dict[str, swarmfield.metrics.VehicleLimits]
        """The speed and steering limits of each group's vehicle model, keyed by group name
        (for the metrics)."""
        from swarmfield.metrics import VehicleLimits
        from swarmfield.scenario.build import build_vehicle

        out = {}
        for k, name in enumerate(self.group_names):
            v = build_vehicle(self.scenario, k)
            out[name] = VehicleLimits(
                max_speed=getattr(v, "max_speed", None),
                wheelbase=getattr(v, "wheelbase", None),
                steer_limit=getattr(v, "steer_limit", None),
                max_turn_rate=getattr(v, "max_turn_rate", None),
            )
        return out

    @property
    def event_times(self) -> list[float]:
        """Times (s) the scenario's events were applied (the first step at or after each
        ``at``; empty when it has none)."""
        from swarmfield.recovery import event_times

        return event_times(self.scenario)

    def series(
        self,
        traj: pd.DataFrame | None = None,
        ref: pd.DataFrame | None = None,
        groups: pd.DataFrame | None = None,
    ) -> pd.DataFrame:
        """Per-frame metrics of the whole swarm (see :func:`swarmfield.metrics.time_series`),
        each robot against its group's formation in force at the frame's time."""
        from swarmfield.metrics import time_series

        return time_series(
            self.trajectory() if traj is None else traj,
            self.reference() if ref is None else ref,
            self.formation_schedules,
            limits=self.group_limits,
            groups=self.groups() if groups is None else groups,
        )

    def group_series(
        self,
        traj: pd.DataFrame | None = None,
        ref: pd.DataFrame | None = None,
        groups: pd.DataFrame | None = None,
    ) -> dict[str, pd.DataFrame]:
        """Per-frame metrics of each group's robots alone, keyed by group name (see
        :func:`swarmfield.metrics.group_series`)."""
        from swarmfield.metrics import group_series

        return group_series(
            self.trajectory() if traj is None else traj,
            self.reference() if ref is None else ref,
            self.formation_schedules,
            limits=self.group_limits,
            groups=self.groups() if groups is None else groups,
        )

    def write_metrics(self, extra: dict[str, Any] | None = None) -> dict[str, Any]:
        """Compute the summary and write ``metrics.json`` atomically.

        Top-level keys describe the whole swarm (each robot measured against its own group's
        formation); a scenario with ``[[swarm.groups]]`` adds ``groups``: the same summary
        for each group's robots alone, keyed by group name. A run with leaders
        (``[leader]``) adds the leader's handovers
        (:func:`swarmfield.metrics.leader_handovers`).
        """
        return self._write_metrics(self._tables(), extra)

    def write_outputs(self, extra: dict[str, Any] | None = None, plots: bool = True):
        """:meth:`write_metrics` and, with ``plots``, :meth:`write_plots`, reading the tables
        and computing the per-frame metrics once for both; returns the metrics."""
        tables = self._tables()
        m = self._write_metrics(tables, extra)
        if plots:
            self._write_plots(tables)
        return m

    def _tables(self) -> _Tables:
        traj, ref, groups = self.trajectory(), self.reference(), self.groups()
        per = self.group_series(traj, ref, groups) if len(self.group_names) > 1 else None
        return _Tables(traj, ref, groups, self.series(traj, ref, groups), per)

    def _write_metrics(self, tables: _Tables, extra: dict[str, Any] | None) -> dict[str, Any]:
        from swarmfield.metrics import group_index, leader_handovers, summarize
        from swarmfield.recovery import recovery_metrics

        traj, ref, series = tables.traj, tables.ref, tables.series
        path = self.scenario.path
        goal = None if path is None else path.waypoints[-1]
        m: dict[str, Any] = {"scenario": self.scenario.name}
        m.update(
            summarize(
                series,
                traj,
                ref,
                target_radius=self.formation_schedule.final[1],
                goal=goal,
                limits=self.limits,
            )
        )
        m.update(recovery_metrics(traj, ref, self.scenario, self.ring_radius))
        m.update(leader_handovers(series, ref, dt=self.scenario.dt, event_times=self.event_times))
        if self.scenario.swarm.groups is not None:
            names = list(self.group_names)
            g_all = group_index(traj, names)
            per = (
                tables.per
                if tables.per is not None
                else self.group_series(traj, ref, tables.groups)
            )
            m["groups"] = {
                name: summarize(
                    per[name],
                    traj[g_all == k],
                    ref,
                    target_radius=self.formation_schedules[name].final[1],
                    goal=goal,
                    limits=self.group_limits[name],
                )
                for k, name in enumerate(names)
            }
        m.update(extra or {})
        atomic_write_json(self.run_dir / "metrics.json", m)
        return m

    def plot(self, ax=None, traj=None, ref=None):  # -> PlotResult
        """Fig. 4-style plot of the run (see :func:`swarmfield.viz.formation.plot_formation`);
        a 3D run gets a top (x–y) and a side view."""
        from swarmfield.viz.formation import plot_formation

        sc = self.scenario
        return plot_formation(
            self.trajectory() if traj is None else traj,
            self.reference() if ref is None else ref,
            self.formation_schedules,
            obstacles=[(o.center, o.radius) for o in sc.obstacles],
            ax=ax,
            title=sc.name,
        )

    def plot_snapshots(self, ax=None, traj=None, ref=None, times=None):  # -> PlotResult
        """Figs. 5–7-style snapshots at t_b, t_m, t_f (:func:`swarmfield.viz.snapshots`)."""
        from swarmfield.viz.snapshots import plot_snapshots

        sc = self.scenario
        return plot_snapshots(
            self.trajectory() if traj is None else traj,
            self.reference() if ref is None else ref,
            self.formation_schedules,
            obstacles=[(o.center, o.radius) for o in sc.obstacles],
            waypoints=None if sc.path is None else sc.path.waypoints,
            times=times,
            ax=ax,
            title=sc.name,
        )

    def plot_metrics(self, series=None, groups=None):  # -> SeriesPlot
        """Metrics over time with the events marked (:func:`swarmfield.viz.series`); the
        path-tracking panels only for a formation that follows a path; with several groups,
        each group's band error and separation too (``groups``: :meth:`group_series`)."""
        from swarmfield.viz.series import plot_metrics

        if groups is None and len(self.group_names) > 1:
            groups = self.group_series()
        return plot_metrics(
            self.series() if series is None else series,
            events=self.event_times,
            path=self.moving,
            title=self.scenario.name,
            groups=groups,
            long_axis=self.elongated,
        )

    @property
    def elongated(self) -> bool:
        """Whether any formation in force over the run has a long axis (its band's in-plane
        semi-axes differ by at least :data:`swarmfield.metrics.frame.ELONGATED_RATIO`)."""
        from swarmfield.fields.formation import band_axes
        from swarmfield.metrics.frame import ELONGATED_RATIO

        for schedule in self.formation_schedules.values():
            for form in schedule.params:
                a, b = sorted(band_axes(form)[:2])
                if form.shape != "shell" and b >= ELONGATED_RATIO * a:
                    return True
        return False

    def write_plots(self) -> list[Path]:
        """Write ``formation.png``, ``snapshots.png`` and ``metrics.png`` (each atomically)
        and return the paths written."""
        return self._write_plots(self._tables())

    def _write_plots(self, tables: _Tables) -> list[Path]:
        traj, ref = tables.traj, tables.ref
        figures = {
            "formation.png": (self.plot(traj=traj, ref=ref).figure, 120),
            "snapshots.png": (self.plot_snapshots(traj=traj, ref=ref).figure, 110),
            "metrics.png": (self.plot_metrics(tables.series, tables.per).figure, 90),
        }
        paths = []
        for name, (fig, dpi) in figures.items():
            path = self.run_dir / name
            atomic_write(path, lambda p, f=fig, d=dpi: f.savefig(p, dpi=d, format="png"))
            paths.append(path)
        return paths

    def _repr_png_(self) -> bytes:
        """The run's Fig. 4-style figure as PNG bytes, so that a ``Result`` shows inline in
        Jupyter (:func:`swarmfield.viz.notebook.result_png`)."""
        from swarmfield.viz.notebook import result_png

        return result_png(self)

    def view(self, height: int = 820):  # -> swarmfield.viewer.notebook.ViewerFrame
        """The interactive viewer of this run, embedded in a notebook cell (an iframe of the
        self-contained page ``swarmfield view`` writes; ``height`` in px). ``.save(PATH)``
        writes the page to a file."""
        from swarmfield.viewer.notebook import view

        return view(self.run_dir, height=height)

    def save(self, directory: str | Path) -> Path:
        """Copy the whole run directory to ``directory`` (which must not exist)."""
        dst = Path(directory)
        shutil.copytree(self.run_dir, dst)
        return dst


def _read(path: Path, sort: list[str]) -> pd.DataFrame:
    """The committed rows of one dataset of a run (``path`` is RUN/trajectory or RUN/reference).

    Only chunks named in the manifest are read, so a chunk renamed into place just before a
    crash (complete but not yet committed) is never counted.
    """
    table = read_committed(path.parent, path.name)
    return table.to_pandas().sort_values(sort, kind="stable").reset_index(drop=True)
