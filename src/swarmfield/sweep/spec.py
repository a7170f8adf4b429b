"""Sweep, tune, sensitivity and design files: the schema, loading, and the points they name.

Each file is TOML (or YAML with the same keys), validated strictly like a scenario: unknown
keys are refused with a "did you mean", a string is never taken for a number, and every
problem is one :class:`~swarmfield.scenario.load.ScenarioError` line naming the key path.

Every file names a ``base`` scenario (a preset name, or a scenario file whose path is read
relative to the spec file) and may override it in ``[set]`` (as ``swarmfield run --set``:
dotted keys or nested tables). Varied keys (``axes``, ``params``) are scenario key paths such
as ``avoidance.distance``; they are checked against the scenario schema when the file loads,
while their *values* are checked per run (a bad value makes an ``error`` row, not a failed
sweep).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from swarmfield.scenario.errors import format_error, show
from swarmfield.scenario.keys import assign_paths as assign
from swarmfield.scenario.keys import flatten_updates, key_walk, nearest_key
from swarmfield.scenario.load import ScenarioError, load_scenario, preset_path, read_file
from swarmfield.scenario.schema import Scenario
from swarmfield.sweep.seeds import run_seeds

Scalar = bool | int | float | str
Finite = Annotated[float, Field(allow_inf_nan=False)]
#: Keys a sweep never varies: the run seed comes from ``seeds`` and ``seed``.
RESERVED = ("seed",)


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class Grid(_Spec):
    """``grid = {start, stop, num}`` (or ``step``): evenly spaced values, ``stop`` included."""

    start: Finite
    stop: Finite
    num: Annotated[int, Field(ge=1, le=10_000_000)] | None = None
    step: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    #: Space the values evenly in log (start and stop > 0; with ``num`` only).
    log: bool = False

    @model_validator(mode="after")
    def _one(self) -> Grid:
        if (self.num is None) == (self.step is None):
            raise ValueError("give exactly one of num and step")
        if self.log and (self.step is not None or self.start <= 0 or self.stop <= 0):
            raise ValueError("log = true needs num (not step) and start, stop > 0")
        if self.step is not None and self.stop < self.start:
            raise ValueError(f"stop = {show(self.stop)}: must be >= start with step")
        return self

    def values(self) -> list[float]:
        """The grid's values (floats)."""
        if self.num is not None:
            space = np.geomspace if self.log else np.linspace
            return [float(v) for v in space(self.start, self.stop, self.num)]
        n = math.floor((self.stop - self.start) / self.step + 1e-9) + 1
        return [float(self.start + k * self.step) for k in range(n)]


def _check_range(low: float, high: float, log: bool) -> None:
    """A range ``[low, high]`` (log-spaced when ``log``) of a sweep axis or a parameter."""
    if not high > low:
        raise ValueError(f"high = {show(high)}: must be > low = {show(low)}")
    if log and low <= 0:
        raise ValueError("log = true needs low > 0")


class Random(_Spec):
    """``random = {low, high, count, seed}``: values drawn uniformly (or log-uniformly)."""

    low: Finite
    high: Finite
    count: Annotated[int, Field(ge=1, le=10_000_000)]
    seed: Annotated[int, Field(ge=0)] = 0
    log: bool = False
    #: Draw integers from low to high inclusive.
    integer: bool = False

    @model_validator(mode="after")
    def _range(self) -> Random:
        _check_range(self.low, self.high, self.log)
        if self.integer and self.log:
            raise ValueError("integer and log cannot be combined")
        return self

    def values(self) -> list[Scalar]:
        """The drawn values, reproducible from ``seed``."""
        rng = np.random.default_rng(self.seed)
        if self.integer:
            lo, hi = math.ceil(self.low), math.floor(self.high) + 1
            return [int(v) for v in rng.integers(lo, hi, self.count)]
        if self.log:
            lo, hi = math.log(self.low), math.log(self.high)
            return [float(math.exp(v)) for v in rng.uniform(lo, hi, self.count)]
        return [float(v) for v in rng.uniform(self.low, self.high, self.count)]


class Axis(_Spec):
    """One ``[[axes]]`` entry: a scenario key and its values (``values``, ``grid`` or
    ``random``)."""

    key: str
    values: Annotated[list[Scalar | list[Finite]], Field(min_length=1)] | None = None
    grid: Grid | None = None
    random: Random | None = None

    @model_validator(mode="after")
    def _one(self) -> Axis:
        given = [n for n in ("values", "grid", "random") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError(
                f"axis {self.key!r}: give exactly one of values, grid, random"
                + (f" (got {', '.join(given)})" if given else "")
            )
        return self

    def points(self) -> list[Any]:
        """The axis's values, in order."""
        if self.values is not None:
            return list(self.values)
        return (self.grid or self.random).values()  # type: ignore[union-attr]


class _Based(_Spec):
    """The keys every file shares: the base scenario, overrides and seeds."""

    base: str = "paper-circle"
    set_: Annotated[dict[str, Any], Field(alias="set")] = {}
    #: Runs per point; run k of every point uses the same derived seed (common random
    #: numbers), so points differ by their values, not by their start. A list gives the run
    #: seeds themselves (e.g. ``[1]``: the preset's own start).
    seeds: (
        Annotated[int, Field(ge=1, le=100_000)]
        | Annotated[list[Annotated[int, Field(ge=0, le=2**63 - 1)]], Field(min_length=1)]
    ) = 1
    #: The file's seed, from which every run seed is derived.
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = 0
    #: Derive a different seed for every point too (seeds then differ between points).
    seed_per_point: bool = False

    @model_validator(mode="after")
    def _seeds(self) -> _Based:
        if isinstance(self.seeds, list):
            if self.seed_per_point:
                raise ValueError("seed_per_point needs seeds = a count, not a list of seeds")
            if len(set(self.seeds)) != len(self.seeds):
                raise ValueError(f"seeds = {show(self.seeds)}: a seed is listed twice")
        return self

    @property
    def n_seeds(self) -> int:
        """Runs per point."""
        return len(self.seeds) if isinstance(self.seeds, list) else self.seeds

    def run_seeds(self, point: int | None = None) -> list[int]:
        """The run seeds of a point (the same for every point unless seed_per_point)."""
        return run_seeds(self.seeds, self.seed, point if self.seed_per_point else None)


class SweepSpec(_Based):
    """A sweep file: a base scenario, ``[[axes]]`` over scenario keys, ``seeds`` per point."""

    #: No axes: the base alone, ``seeds`` times (how much does the start matter?).
    axes: list[Axis] = []
    #: "product": every combination of the axes' values; "zip": the k-th values together.
    combine: Literal["product", "zip"] = "product"


class Param(_Spec):
    """One ``[[params]]`` entry of a tune or sensitivity file: a key and its range."""

    key: str
    low: Finite
    high: Finite
    log: bool = False
    integer: bool = False

    @model_validator(mode="after")
    def _range(self) -> Param:
        _check_range(self.low, self.high, self.log)
        return self


class Term(_Spec):
    """One ``[[objective.terms]]``: ``weight`` × ``metric`` (a metrics.json key)."""

    metric: str
    weight: Finite = 1.0
    #: Value used when a run has no such value (e.g. a ring that never converges has no
    #: ``time_to_converge_s``; the run's duration is a natural choice). Without it such a
    #: trial is infeasible.
    missing: Finite | None = None


class Constraint(_Spec):
    """One ``[[objective.constraints]]``: ``metric`` ≥ ``min`` and/or ≤ ``max`` in every run."""

    metric: str
    min: Finite | None = None
    max: Finite | None = None

    @model_validator(mode="after")
    def _bound(self) -> Constraint:
        if self.min is None and self.max is None:
            raise ValueError(f"constraint on {self.metric!r}: give min, max or both")
        return self


class Objective(_Spec):
    """``[objective]``: minimise Σ weight·metric (aggregated over the seeds) subject to the
    constraints. A negative weight maximises its metric."""

    terms: Annotated[list[Term], Field(min_length=1)]
    constraints: list[Constraint] = []
    #: How the per-seed objective values of a trial combine: their mean or the worst (max).
    aggregate: Literal["mean", "max"] = "mean"


class TuneSpec(_Based):
    """A tune file: ``[[params]]`` searched by optuna to minimise ``[objective]``."""

    params: Annotated[list[Param], Field(min_length=1)]
    objective: Objective
    trials: Annotated[int, Field(ge=1, le=1_000_000)] = 30
    sampler: Literal["tpe", "cmaes", "random"] = "tpe"
    #: Evaluate the base scenario's own values as the first trial (the reference to beat).
    baseline: bool = True
    #: Trials evaluated at once (default: one per worker thread of the cluster).
    parallel: Annotated[int, Field(ge=1, le=100_000)] | None = None


class SensitivitySpec(_Based):
    """A sensitivity file: Sobol indices of ``metrics`` with respect to ``[[params]]``."""

    params: Annotated[list[Param], Field(min_length=2)]
    metrics: Annotated[list[str], Field(min_length=1)]
    #: N of Saltelli's scheme (a power of 2): N·(D + 2) runs, N·(2D + 2) with second order.
    samples: Annotated[int, Field(ge=2, le=2**24)] = 64
    second_order: bool = False
    conf_level: Annotated[float, Field(gt=0, lt=1)] = 0.95
    #: Value used for a metric a run does not have (e.g. ``time_to_converge_s`` of a ring that
    #: never converges).
    missing: dict[str, Finite] = {}

    @model_validator(mode="after")
    def _pow2(self) -> SensitivitySpec:
        if self.samples & (self.samples - 1):
            raise ValueError(
                f"samples = {self.samples}: must be a power of 2 (Sobol' sequence), e.g. "
                f"{1 << (self.samples.bit_length() - 1)} or {1 << self.samples.bit_length()}"
            )
        return self


class DesignSpec(_Spec):
    """A design file: the closed-form rule from a ring radius, band widths and ε."""

    base: str = "paper-circle"
    set_: Annotated[dict[str, Any], Field(alias="set")] = {}
    name: str | None = None
    #: Ring radius r* (ft) where S_in = S_out (the formation radius measure).
    radius: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    #: Tolerance ε of "reached": each limiting function is within ε of its limit at its width.
    epsilon: Annotated[float, Field(gt=0, lt=0.5)] = 0.05
    #: ΔR_in (ft): S_in rises from 0 at d_c to within ε of 1/2 at d_c + ΔR_in.
    band_in: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    #: ΔR_out (ft): S_out falls from 1/2 at the centre to ε at ΔR_out.
    band_out: Annotated[float, Field(gt=0, allow_inf_nan=False)]
    #: ΔR⊥ (ft): N⊥ falls from 1 at d_c to ε at d_c ± ΔR⊥.
    band_perp: Annotated[float, Field(gt=0, allow_inf_nan=False)]


S = TypeVar("S", bound=_Spec)


# -- loading ------------------------------------------------------------------------------------


def read_spec(path: str | Path, model: type[S], overrides: Mapping[str, Any] | None = None) -> S:
    """Read and validate a spec file (TOML or YAML); ``overrides`` replace top-level keys.

    Raises :class:`ScenarioError` with one line naming the file and the key.
    """
    p = Path(path)
    data = read_file(p)
    data.update({k: v for k, v in (overrides or {}).items() if v is not None})
    spec = validate_spec(data, model, where=str(p))
    return spec


def spec_and_dir(
    spec: S | str | Path, model: type[S], spec_dir: str | Path | None
) -> tuple[S, str | Path]:
    """A spec given as itself or as a file, and the folder its relative paths start from
    (``spec_dir``, else the file's folder, else ".")."""
    if not isinstance(spec, model):
        spec_dir = Path(spec).parent if spec_dir is None else spec_dir
        spec = read_spec(spec, model)
    return spec, spec_dir or "."


def validate_spec(data: Mapping[str, Any], model: type[S], *, where: str = "spec") -> S:
    """Validate plain data against a spec model; check its scenario keys."""
    try:
        spec = model.model_validate(dict(data), strict=True)
    except ValidationError as exc:
        raise ScenarioError(f"{where}: {format_error(exc, dict(data), root=model)}") from None
    keys: list[tuple[str, str]] = []
    if isinstance(spec, SweepSpec):
        keys = [(f"axes[{k}].key", a.key) for k, a in enumerate(spec.axes)]
    elif isinstance(spec, TuneSpec | SensitivitySpec):
        keys = [(f"params[{k}].key", p.key) for k, p in enumerate(spec.params)]
    seen: dict[str, str] = {}
    for loc, key in keys:
        problem = key_problem(key)
        if problem is None and key in seen:
            problem = f"{key!r} is also varied by {seen[key]}"
        if problem is not None:
            raise ScenarioError(f"{where}: {loc} = {show(key)}: {problem}")
        seen[key] = loc
    return spec


def key_problem(key: str) -> str | None:
    """Why ``key`` (a dotted scenario key path) cannot be varied, or None when it can."""
    parts = key.split(".")
    if not all(parts):
        return "not a dotted key path such as avoidance.distance"
    if key in RESERVED:
        return "the run seed comes from `seeds` and `seed`; do not vary it"
    depth, problem, model = key_walk(Scenario, parts)
    where = ".".join(parts[:depth]) or "the scenario"
    if problem == "value":
        return f"unknown scenario key: {where} is a value, not a table"
    if problem == "unknown":
        hint = nearest_key(parts, depth, model)
        if hint is not None:
            return f"unknown scenario key; did you mean {hint!r}?"
        return f"unknown scenario key; {where} has: {', '.join(model.model_fields)}"
    if model is not None and model is not Scenario:
        return f"{key} is a table; name one of its keys: {', '.join(model.model_fields)}"
    return None


def base_data(spec: _Based | DesignSpec, spec_dir: str | Path = ".") -> dict[str, Any]:
    """The base scenario's data with ``[set]`` applied, checked to load (plain data)."""
    name = spec.base
    p = Path(name)
    looks_like_file = p.suffix.lower() in (".toml", ".yaml", ".yml") or "/" in name
    if looks_like_file:
        data = read_file(p if p.is_absolute() else Path(spec_dir) / p)
    else:
        data = read_file(preset_path(name))
    updates = flatten_updates(spec.set_)
    data = assign(data, updates)
    try:
        load_scenario(data)
    except ScenarioError as exc:
        what = "base with [set]" if updates else "base"
        raise ScenarioError(f"{what} {name!r}: {exc}") from None
    return data


# -- points ---------------------------------------------------------------------------------------


def sweep_points(spec: SweepSpec) -> list[dict[str, Any]]:
    """The points of a sweep: one dict (key path → value) per combination of the axes."""
    columns = [a.points() for a in spec.axes]
    keys = [a.key for a in spec.axes]
    if spec.combine == "zip":
        sizes = {a.key: len(c) for a, c in zip(spec.axes, columns, strict=True)}
        if len(set(sizes.values())) > 1:
            listed = ", ".join(f"{k}: {n}" for k, n in sizes.items())
            raise ScenarioError(f'combine = "zip": the axes need as many values each ({listed})')
        rows = zip(*columns, strict=True)
    else:
        rows = itertools.product(*columns)
    return [dict(zip(keys, row, strict=True)) for row in rows]


def param_value(param: Param, x: float) -> Scalar:
    """A sampled value of ``param`` as the scenario takes it (rounded when integer)."""
    return int(round(x)) if param.integer else float(x)
