"""Sensitivity: Sobol' indices of metrics with respect to scenario keys (SALib).

The parameters are sampled with Saltelli's scheme on a scrambled Sobol' sequence
(:func:`SALib.sample.sobol.sample`: N·(D + 2) points, N·(2D + 2) with second order), each
point is run ``seeds`` times as a sweep (same seeds at every point, so the indices measure the
parameters, not the start) on the Dask cluster, and each metric's mean over the seeds is
analysed with :func:`SALib.analyze.sobol.analyze`: first-order S1 and total ST indices with
bootstrap confidence intervals (and S2 with ``second_order``). A ``log = true`` parameter is
sampled uniformly in its logarithm.

Output in ``DIR`` (beside the sweep's ``results.parquet``, resumable like a sweep):
``sobol.parquet`` (metric, param, S1, S1_conf, ST, ST_conf), ``sobol2.parquet`` with second
order, and ``sobol.png`` (bars with their confidence intervals).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from swarmfield.record.atomic import atomic_write
from swarmfield.scenario.load import ScenarioError
from swarmfield.sweep.driver import Outcome, Plan, Progress, run_plan
from swarmfield.sweep.seeds import derive_seed
from swarmfield.sweep.spec import SensitivitySpec, base_data, param_value, spec_and_dir
from swarmfield.sweep.task import RunConfig, run_one


def problem(spec: SensitivitySpec) -> dict[str, Any]:
    """The SALib problem: names and bounds (in log space for ``log`` parameters)."""
    bounds = [
        [math.log(p.low), math.log(p.high)] if p.log else [p.low, p.high] for p in spec.params
    ]
    return {"num_vars": len(spec.params), "names": [p.key for p in spec.params], "bounds": bounds}


def sample_points(spec: SensitivitySpec) -> list[dict[str, Any]]:
    """Saltelli's sample of the parameters as sweep points (key path → value)."""
    from SALib.sample import sobol

    x = sobol.sample(
        problem(spec), spec.samples, calc_second_order=spec.second_order, seed=spec.seed
    )
    points = []
    for row in x:
        points.append(
            {
                p.key: param_value(p, math.exp(v) if p.log else v)
                for p, v in zip(spec.params, row, strict=True)
            }
        )
    return points


def outputs(results: pd.DataFrame, spec: SensitivitySpec, n_points: int) -> dict[str, np.ndarray]:
    """Each metric's mean over the seeds, per point in sample order (``missing`` fills runs
    without the metric). Raises :class:`ScenarioError` when a value is still missing."""
    out = {}
    ok = results["status"] == "ok"
    for metric in spec.metrics:
        if metric not in results:
            known = [c for c in results.columns if c not in ("run", "point", "replicate")]
            raise ScenarioError(
                f"metrics: {metric!r} is not a column of the runs; columns include "
                f"{', '.join(known[:12])}…"
            )
        v = pd.to_numeric(results[metric], errors="coerce").where(ok)
        if metric in spec.missing:
            v = v.fillna(spec.missing[metric])
        bad = int(v.isna().sum())
        if bad:
            hint = (
                f"give missing.{metric} = VALUE for runs without it"
                if metric not in spec.missing
                else "the runs failed; see the error column of results.parquet"
            )
            raise ScenarioError(
                f"{metric}: no value in {bad} of {len(v)} runs "
                f"({int((~ok).sum())} error rows); {hint}"
            )
        y = v.groupby(results["point"]).mean().reindex(range(n_points))
        if y.isna().any():
            raise ScenarioError(f"{metric}: some points have no committed run; rerun to resume")
        out[metric] = y.to_numpy(dtype=np.float64)
    return out


def analyze(
    spec: SensitivitySpec, y: Mapping[str, np.ndarray]
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Sobol' indices of each metric: (first/total table, second-order table)."""
    from SALib.analyze import sobol

    prob = problem(spec)
    rows, rows2 = [], []
    for metric, values in y.items():
        if np.ptp(values) == 0:
            si = {k: np.full(prob["num_vars"], np.nan) for k in ("S1", "S1_conf", "ST", "ST_conf")}
        else:
            si = sobol.analyze(
                prob,
                values,
                calc_second_order=spec.second_order,
                conf_level=spec.conf_level,
                seed=derive_seed(spec.seed, 0) or 1,  # SALib ignores a seed of 0
            )
        for i, name in enumerate(prob["names"]):
            rows.append(
                {
                    "metric": metric,
                    "param": name,
                    "S1": float(si["S1"][i]),
                    "S1_conf": float(si["S1_conf"][i]),
                    "ST": float(si["ST"][i]),
                    "ST_conf": float(si["ST_conf"][i]),
                }
            )
            if spec.second_order and "S2" in si:
                for j in range(i + 1, prob["num_vars"]):
                    rows2.append(
                        {
                            "metric": metric,
                            "param_i": name,
                            "param_j": prob["names"][j],
                            "S2": float(si["S2"][i, j]),
                            "S2_conf": float(si["S2_conf"][i, j]),
                        }
                    )
    return pd.DataFrame(rows), pd.DataFrame(rows2)


@dataclass(frozen=True)
class SensitivityOutcome:
    """The indices, and the sweep that measured them."""

    indices: pd.DataFrame
    second_order: pd.DataFrame
    sweep: Outcome
    runs: int
    wall_time_s: float


def run_sensitivity(
    spec: SensitivitySpec | str | Path,
    out: str | Path,
    client: Any,
    *,
    spec_dir: str | Path | None = None,
    force: bool = False,
    progress: Progress | None = None,
    task: Callable[[RunConfig, int], Mapping[str, Any]] = run_one,
) -> SensitivityOutcome:
    """Run a sensitivity file on ``client``'s cluster into ``out`` and analyse it."""
    started = time.perf_counter()
    spec, spec_dir = spec_and_dir(spec, SensitivitySpec, spec_dir)
    out = Path(out)
    points = sample_points(spec)
    plan = Plan(
        kind="sensitivity",
        scenario=base_data(spec, spec_dir),
        keys=[p.key for p in spec.params],
        points=points,
        seeds=spec.seeds,
        seed=spec.seed,
        seed_per_point=spec.seed_per_point,
        spec=spec.model_dump(mode="json", by_alias=True),
    )
    sweep = run_plan(plan, out, client, force=force, progress=progress, task=task)
    first, second = analyze(spec, outputs(sweep.results, spec, len(points)))
    atomic_write(out / "sobol.parquet", lambda p: first.to_parquet(p, index=False))
    if spec.second_order:
        atomic_write(out / "sobol2.parquet", lambda p: second.to_parquet(p, index=False))
    from swarmfield.sweep.plots import write_sobol_plot

    write_sobol_plot(first, out / "sobol.png", conf_level=spec.conf_level, n=spec.samples)
    return SensitivityOutcome(first, second, sweep, len(plan.runs()), time.perf_counter() - started)
