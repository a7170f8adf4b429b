"""One run of a sweep: ``run_one(config, seed) -> row``, pure and picklable.

A worker calls :func:`run_one` with a :class:`RunConfig` (plain data: the base scenario with
``[set]`` applied, the point's values) and a seed. It runs the scenario with the library's
public API (:func:`swarmfield.simulate`, plots off) in a temporary run directory that it
deletes afterwards (or in ``keep_dir``, kept, for ``--keep-trajectories``), and returns one
row: the varied values under their key names, ``seed``, ``status`` (``"ok"`` or
``"error"``), ``error`` (the one-line message), ``warnings`` (what the library warned
about, e.g. an infeasible spacing), ``wall_time_s`` and every scalar of ``metrics.json``.
It never raises for a run that fails: a bad value
(:class:`~swarmfield.scenario.load.ScenarioError`), a divergence
(:class:`~swarmfield.simulation.NonFiniteStateError`) or any other exception becomes an
``error`` row.

The simulation runs single-threaded (``numba.set_num_threads(1)`` in the calling thread):
parallelism comes from the workers, never from threads inside one of them.
"""

from __future__ import annotations

import hashlib
import json
import tempfile
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarmfield.sweep.seeds import derive_seed
from swarmfield.sweep.spec import assign

__all__ = ["RunConfig", "derive_seed", "metric_columns", "run_key", "run_one"]

#: metrics.json keys that describe the run rather than measure it (the row has its own).
NOT_METRICS = frozenset({"scenario", "complete", "status", "error", "wall_time_s"})
#: The first columns of a row, in order (the varied values follow ``point``/``replicate``).
ID_COLUMNS = ("run", "point", "replicate")
STATUS_COLUMNS = ("seed", "status", "error", "warnings", "wall_time_s")


@dataclass(frozen=True)
class RunConfig:
    """What a run needs, as plain picklable data.

    Attributes
    ----------
    scenario : the scenario data (a dict as read from TOML), before the point's values.
    values : key path → value for this point (e.g. ``{"avoidance.distance": 6.0}``).
    key : the run's identity in its sweep directory (see :func:`run_key`).
    keep_dir : write the run directory there and keep it (None: a temporary one, deleted).
    """

    scenario: Mapping[str, Any]
    values: Mapping[str, Any] = field(default_factory=dict)
    key: str = ""
    keep_dir: str | None = None


def run_key(values: Mapping[str, Any], seed: int) -> str:
    """A run's identity: a hash of its values and seed (the same run has the same key in
    every rerun of its sweep, whatever order the points come in)."""
    text = json.dumps({"values": dict(values), "seed": int(seed)}, sort_keys=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:20]


def single_threaded() -> None:
    """Run the compiled engine on one thread in the calling thread (numba's setting is per
    thread); BLAS threads are set by the worker's environment (``OMP_NUM_THREADS`` …)."""
    import numba

    numba.set_num_threads(1)


def one_line(exc: BaseException) -> str:
    """The exception as one line: its message (its type when it has none)."""
    text = " ".join(str(exc).split())
    name = type(exc).__name__
    if not text:
        return name
    known = ("ScenarioError", "NonFiniteStateError", "OutputDirError")
    return text if name in known else f"{name}: {text}"


def metric_columns(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The scalar metrics of ``metrics.json`` as row columns (nested tables as ``a.b``;
    lists are left out: they live in the run's own metrics.json)."""
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        if key in NOT_METRICS:
            continue
        if isinstance(value, Mapping):
            for sub, v in metric_columns(value).items():
                out[f"{key}.{sub}"] = v
        elif value is None or isinstance(value, bool | int | float | str):
            out[key] = value
    return out


def run_one(config: RunConfig, seed: int) -> dict[str, Any]:
    """Run one scenario and return its row (never raises for a failed run; see the module)."""
    import swarmfield

    started = time.perf_counter()
    single_threaded()
    row: dict[str, Any] = {"run_key": config.key, **dict(config.values), "seed": int(seed)}
    metrics: dict[str, Any] = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            data = assign(config.scenario, {**dict(config.values), "seed": int(seed)})
            sc = swarmfield.load_scenario(data)
            if config.keep_dir is not None:
                result = swarmfield.simulate(sc, config.keep_dir, plots=False, force=True)
                metrics = result.metrics
                row["run_dir"] = str(config.keep_dir)
            else:
                with tempfile.TemporaryDirectory(prefix="swarmfield-run-") as tmp:
                    metrics = swarmfield.simulate(sc, Path(tmp) / "run", plots=False).metrics
            row.update(status="ok", error=None)
        except Exception as exc:  # a failed run is a row, never a failed sweep
            row.update(status="error", error=one_line(exc))
    messages = list(dict.fromkeys(" ".join(str(w.message).split()) for w in caught))
    row["warnings"] = " | ".join(messages) if messages else None
    row["wall_time_s"] = time.perf_counter() - started
    row.update(metric_columns(metrics))
    return row
