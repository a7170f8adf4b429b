"""A finished (or interrupted) run, read back from its run directory."""

from __future__ import annotations

import json
import shutil
from functools import cached_property
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow.dataset as ds

from swarmfield.fields.formation import ring_radius
from swarmfield.record.atomic import atomic_write, atomic_write_json
from swarmfield.scenario.build import build_formation
from swarmfield.scenario.load import load_scenario
from swarmfield.scenario.schema import Scenario


class Result:
    """The recording of a run in ``run_dir``: tables, metrics and plots.

    Reads lazily; the trajectory is loaded only when asked for.
    """

    def __init__(self, run_dir: str | Path) -> None:
        self.run_dir = Path(run_dir)

    @cached_property
    def scenario(self) -> Scenario:
        """The resolved scenario of the run."""
        return load_scenario(self.run_dir / "scenario.toml")

    def trajectory(self) -> pd.DataFrame:
        """One row per robot per recorded instant (sorted by t, then robot)."""
        return _read(self.run_dir / "trajectory", ["t", "robot"])

    def reference(self) -> pd.DataFrame:
        """One row per recorded instant: the formation centre and its heading."""
        return _read(self.run_dir / "reference", ["t"])

    def to_pandas(self) -> pd.DataFrame:
        """The trajectory as a DataFrame (same as :meth:`trajectory`)."""
        return self.trajectory()

    @property
    def metrics(self) -> dict[str, Any]:
        """``metrics.json`` as a dict."""
        return json.loads((self.run_dir / "metrics.json").read_text(encoding="utf-8"))

    @cached_property
    def ring_radius(self) -> float:
        """Where S_in = S_out for the run's formation (ft)."""
        return ring_radius(build_formation(self.scenario))

    def series(self) -> pd.DataFrame:
        """Per-frame metrics (see :func:`swarmfield.metrics.time_series`)."""
        from swarmfield.metrics import time_series

        return time_series(
            self.trajectory(), self.reference(), build_formation(self.scenario), self.ring_radius
        )

    def write_metrics(self, extra: dict[str, Any] | None = None) -> dict[str, Any]:
        """Compute the summary and write ``metrics.json`` atomically."""
        from swarmfield.metrics import summarize

        traj, ref = self.trajectory(), self.reference()
        from swarmfield.metrics import time_series

        series = time_series(traj, ref, build_formation(self.scenario), self.ring_radius)
        m = {"scenario": self.scenario.name}
        m.update(summarize(series, traj, ref, target_radius=self.ring_radius))
        m.update(extra or {})
        atomic_write_json(self.run_dir / "metrics.json", m)
        return m

    def plot(self, ax=None):  # -> PlotResult
        """Fig. 4-style plot of the run (see :func:`swarmfield.viz.formation.plot_formation`)."""
        from swarmfield.viz.formation import plot_formation

        sc = self.scenario
        return plot_formation(
            self.trajectory(),
            self.reference(),
            build_formation(sc),
            self.ring_radius,
            obstacles=[(o.center, o.radius) for o in sc.obstacles],
            ax=ax,
            title=sc.name,
        )

    def write_plots(self) -> list[Path]:
        """Write ``formation.png`` (atomically) and return the paths written."""
        res = self.plot()
        path = self.run_dir / "formation.png"
        atomic_write(path, lambda p: res.figure.savefig(p, dpi=120, format="png"))
        return [path]

    def save(self, directory: str | Path) -> Path:
        """Copy the whole run directory to ``directory`` (which must not exist)."""
        dst = Path(directory)
        shutil.copytree(self.run_dir, dst)
        return dst


def _read(path: Path, sort: list[str]) -> pd.DataFrame:
    table = ds.dataset(path, format="parquet").to_table()
    return table.to_pandas().sort_values(sort, kind="stable").reset_index(drop=True)
