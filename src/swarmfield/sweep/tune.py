"""Tuning: optuna searches scenario keys to minimise an objective built from metrics.

Each trial is the base scenario with the trial's values, run once per seed (the same seeds
in every trial: trials differ by their values, not their start). The runs are
:func:`~swarmfield.sweep.task.run_one` tasks on the same Dask cluster as a sweep; several
trials are in flight at once (optuna's ask/tell; TPE uses the constant liar for them).

Objective: for each run, J = Σ weight·metric over ``[[objective.terms]]`` (a term's
``missing`` stands in for a metric the run does not have); J of the seeds combine by their
mean (or worst, ``aggregate = "max"``). A trial is *feasible* when every run finished and
every ``[[objective.constraints]]`` holds in every run; an infeasible trial scores
``PENALTY`` + J (TPE also gets the constraint violations). The best trial is the feasible one
of least value.

Output in ``DIR``: ``results.parquet`` (one row per run, with ``trial``), ``study.parquet``
(one row per trial: values, objective, feasibility, the terms), ``study.journal`` (optuna's
storage: rerunning the same command continues the study up to ``trials``), ``best.toml`` (the
base scenario with the best values, validated), ``best.json`` and ``search.png``.
"""

from __future__ import annotations

import math
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import tomli_w

from swarmfield.record.atomic import atomic_write, atomic_write_json, atomic_write_text
from swarmfield.scenario.load import load_scenario
from swarmfield.sweep.cluster import thread_count
from swarmfield.sweep.driver import Progress, Run, ordered_columns, row_of
from swarmfield.sweep.spec import (
    Param,
    TuneSpec,
    assign,
    base_data,
    param_value,
    spec_and_dir,
)
from swarmfield.sweep.store import RowStore
from swarmfield.sweep.task import RunConfig, run_key, run_one

#: Added to the value of an infeasible trial (so that any feasible trial ranks better).
PENALTY = 1e6
STUDY = "study.journal"
STUDY_NAME = "swarmfield-tune"


@dataclass(frozen=True)
class Evaluation:
    """A trial's runs judged: the value told to optuna and what it is made of."""

    value: float
    objective: float | None
    feasible: bool
    violation: list[float]
    terms: dict[str, float | None]
    reason: str | None


def evaluate(rows: Sequence[Mapping[str, Any]], spec: TuneSpec) -> Evaluation:
    """Judge a trial from its runs' rows (one per seed); see the module docstring."""
    obj = spec.objective
    per_run: list[float] = []
    reason: str | None = None
    for row in rows:
        if row.get("status") != "ok":
            reason = reason or f"a run failed: {row.get('error')}"
            continue
        j = 0.0
        for term in obj.terms:
            v = _number(row.get(term.metric))
            if v is None:
                v = term.missing
            if v is None:
                reason = reason or f"{term.metric} is missing (give the term a `missing` value)"
                j = math.nan
                break
            j += term.weight * v
        if not math.isnan(j):
            per_run.append(j)
    violation = []
    for c in obj.constraints:
        worst = 0.0
        for row in rows:
            v = _number(row.get(c.metric))
            if v is None:
                worst = max(worst, PENALTY)
                continue
            if c.min is not None:
                worst = max(worst, c.min - v)
            if c.max is not None:
                worst = max(worst, v - c.max)
        violation.append(worst)
        if worst > 0 and reason is None:
            reason = f"constraint on {c.metric} violated by {worst:.4g}"
    complete = len(per_run) == len(rows) and len(rows) > 0
    objective = None
    if complete:
        objective = float(np.mean(per_run) if obj.aggregate == "mean" else np.max(per_run))
    feasible = complete and all(v <= 0 for v in violation)
    value = objective if objective is not None else 0.0
    if not feasible:
        value += PENALTY
    terms = {}
    for term in obj.terms:
        vals = [_number(r.get(term.metric)) for r in rows]
        known = [v for v in vals if v is not None]
        terms[term.metric] = float(np.mean(known)) if known and len(known) == len(vals) else None
    for c in obj.constraints:
        vals = [_number(r.get(c.metric)) for r in rows]
        known = [v for v in vals if v is not None]
        worst = (min(known) if c.min is not None else max(known)) if known else None
        terms.setdefault(c.metric, worst)
    return Evaluation(value, objective, feasible, violation, terms, None if feasible else reason)


def _number(x: Any) -> float | None:
    if isinstance(x, bool) or x is None:
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _value_at(data: Mapping[str, Any], key: str) -> Any:
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def baseline_values(spec: TuneSpec, scenario: Mapping[str, Any]) -> dict[str, Any] | None:
    """The base scenario's own values of the tuned keys (None when one is outside its range
    or not a number)."""
    resolved = load_scenario(scenario).to_dict()
    out = {}
    for p in spec.params:
        v = _number(_value_at(resolved, p.key))
        if v is None or not (p.low <= v <= p.high):
            return None
        out[p.key] = int(v) if p.integer else v
    return out


def _sampler(spec: TuneSpec):
    import optuna

    if spec.sampler == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=spec.seed, warn_independent_sampling=False)
    if spec.sampler == "random":
        return optuna.samplers.RandomSampler(seed=spec.seed)
    return optuna.samplers.TPESampler(seed=spec.seed, multivariate=True, constant_liar=True)


def _suggest(trial: Any, p: Param) -> Any:
    if p.integer:
        return trial.suggest_int(p.key, math.ceil(p.low), math.floor(p.high), log=p.log)
    return trial.suggest_float(p.key, p.low, p.high, log=p.log)


@dataclass(frozen=True)
class TuneOutcome:
    """What :func:`run_tune` found."""

    study: pd.DataFrame
    best: dict[str, Any] | None
    baseline: dict[str, Any] | None
    best_scenario: Path | None
    wall_time_s: float


def run_tune(
    spec: TuneSpec | str | Path,
    out: str | Path,
    client: Any,
    *,
    spec_dir: str | Path | None = None,
    force: bool = False,
    progress: Progress | None = None,
    task: Callable[[RunConfig, int], Mapping[str, Any]] = run_one,
) -> TuneOutcome:
    """Run (or continue) the study of a tune file on ``client``'s cluster into ``out``."""
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend
    from optuna.trial import TrialState

    started = time.perf_counter()
    spec, spec_dir = spec_and_dir(spec, TuneSpec, spec_dir)
    out = Path(out)
    scenario = base_data(spec, spec_dir)
    seeds = spec.run_seeds()
    context = {
        "kind": "tune",
        "scenario": scenario,
        "params": [p.model_dump(mode="json") for p in spec.params],
        "objective": spec.objective.model_dump(mode="json"),
        "sampler": spec.sampler,
        "seeds": spec.seeds,
        "seed": spec.seed,
    }
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    with RowStore(out) as store:
        store.open(
            {
                "kind": "tune",
                "context": context,
                "spec": spec.model_dump(mode="json", by_alias=True),
            },
            force=force,
        )
        if force:
            (out / STUDY).unlink(missing_ok=True)
        done = store.load()
        storage = JournalStorage(JournalFileBackend(str(out / STUDY)))
        study = optuna.create_study(
            study_name=STUDY_NAME,
            storage=storage,
            sampler=_sampler(spec),
            direction="minimize",
            load_if_exists=True,
        )
        for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
            study.tell(t.number, state=TrialState.FAIL)  # stopped mid-trial: ask again
            study.enqueue_trial(dict(t.params), skip_if_exists=False)
        base_vals = baseline_values(spec, scenario) if spec.baseline else None
        if base_vals is not None and not study.trials:
            study.enqueue_trial(base_vals, user_attrs={"baseline": True})
        _search(study, spec, scenario, seeds, out, client, store, done, task, progress)
        trial_rows = _trial_table(study, spec)
        run_rows = []
        for tr in trial_rows:
            for k, s in enumerate(seeds):
                row = done.get(run_key(tr["values"], s))
                if row is not None:
                    run_rows.append({**row, "trial": tr["trial"], "replicate": k})
        keys = ["trial", *[p.key for p in spec.params]]
        cols = ["trial", "replicate"] + [
            c
            for c in ordered_columns(run_rows, keys)
            if c not in ("run", "point", "replicate", "trial")
        ]
        store.write_results([{c: r.get(c) for c in cols} for r in run_rows])
    table = pd.DataFrame([{k: v for k, v in tr.items() if k != "values"} for tr in trial_rows])
    atomic_write(out / "study.parquet", lambda p: table.to_parquet(p, index=False))
    best = _pick(trial_rows, lambda tr: tr["feasible"])
    baseline = _pick(trial_rows, lambda tr: tr["baseline"])
    best_path = None
    if best is not None:
        best_path = out / "best.toml"
        write_scenario(scenario, best["values"], best_path, suffix="tuned")
    summary = {
        "best": None if best is None else _public(best),
        "baseline": None if baseline is None else _public(baseline),
        "trials": len(trial_rows),
        "feasible_trials": int(sum(tr["feasible"] for tr in trial_rows)),
        "seeds": seeds,
    }
    atomic_write_json(out / "best.json", summary)
    from swarmfield.sweep.plots import write_search_plot

    write_search_plot(table, spec, out / "search.png")
    return TuneOutcome(
        table, summary["best"], summary["baseline"], best_path, time.perf_counter() - started
    )


def _public(tr: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in tr.items() if not k.startswith("params.")}


def _pick(rows: Sequence[dict[str, Any]], which: Callable[[dict], bool]) -> dict | None:
    chosen = [r for r in rows if which(r)]
    if not chosen:
        return None
    return min(chosen, key=lambda r: (r["value"], r["trial"]))


def write_scenario(
    scenario: Mapping[str, Any], values: Mapping[str, Any], path: Path, *, suffix: str
) -> Path:
    """Write the scenario with ``values`` set, validated and resolved, atomically."""
    data = assign(scenario, values)
    name = str(data.get("name", "scenario"))
    data["name"] = f"{name}-{suffix}"[:100]
    sc = load_scenario(data)
    atomic_write_text(path, tomli_w.dumps(sc.to_dict()))
    return path


def _trial_table(study: Any, spec: TuneSpec) -> list[dict[str, Any]]:
    from optuna.trial import TrialState

    out = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        ev = t.user_attrs
        row: dict[str, Any] = {
            "trial": t.number,
            "value": t.value,
            "objective": ev.get("objective"),
            "feasible": bool(ev.get("feasible", False)),
            "baseline": bool(ev.get("baseline", False)),
            "reason": ev.get("reason"),
        }
        values = {p.key: t.params[p.key] for p in spec.params if p.key in t.params}
        row.update(values)
        for metric, v in (ev.get("terms") or {}).items():
            row[f"metric.{metric}"] = v
        row["values"] = values
        out.append(row)
    return out


def _search(
    study: Any,
    spec: TuneSpec,
    scenario: Mapping[str, Any],
    seeds: Sequence[int],
    out: Path,
    client: Any,
    store: RowStore,
    done: dict[str, Any],
    task: Callable[[RunConfig, int], Mapping[str, Any]],
    progress: Progress | None,
) -> None:
    """Ask trials, run their seeds on the cluster, tell the values, up to ``spec.trials``."""
    from distributed import as_completed
    from optuna.trial import TrialState

    def complete() -> int:
        return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))

    session = uuid.uuid4().hex[:8]
    ac = as_completed()
    in_flight: dict[int, dict[str, Any]] = {}  # trial number -> its state
    futures: dict[str, tuple[int, Run, Any]] = {}
    parallel = spec.parallel or thread_count(client)
    errors = 0

    def tell(number: int) -> None:
        nonlocal errors
        state = in_flight.pop(number)
        rows = [state["rows"][k] for k in range(len(seeds))]
        ev = evaluate(rows, spec)
        trial = state["trial"]
        trial.set_user_attr("objective", ev.objective)
        trial.set_user_attr("feasible", ev.feasible)
        for c, v in zip(spec.objective.constraints, ev.violation, strict=True):
            trial.set_constraint(f"{c.metric}", v)
        trial.set_constraint("runs complete", 0.0 if ev.objective is not None else 1.0)
        trial.set_user_attr("terms", ev.terms)
        trial.set_user_attr("reason", ev.reason)
        errors += sum(1 for r in rows if r.get("status") != "ok")
        study.tell(trial, ev.value)
        if progress is not None:
            progress(complete(), spec.trials, errors)

    def ask_more() -> None:
        while len(in_flight) < parallel and complete() + len(in_flight) < spec.trials:
            trial = study.ask()
            values = {p.key: param_value(p, _suggest(trial, p)) for p in spec.params}
            state = {"trial": trial, "rows": {}}
            in_flight[trial.number] = state
            for k, s in enumerate(seeds):
                key = run_key(values, s)
                if key in done:
                    state["rows"][k] = done[key]
                    continue
                r = Run(trial.number, trial.number, k, values, s, key)
                fut = client.submit(
                    task,
                    RunConfig(scenario, values, key),
                    s,
                    key=f"swarmfield-tune-{key}-{session}-{trial.number}",
                    pure=False,
                )
                futures[fut.key] = (trial.number, r, fut)
                ac.add(fut)
            if len(state["rows"]) == len(seeds):
                tell(trial.number)

    if progress is not None:
        progress(complete(), spec.trials, 0)
    ask_more()
    try:
        while futures:
            batch = ac.next_batch(block=True)
            rows = []
            for fut in batch:
                number, r, _ = futures.pop(fut.key)
                row = row_of(fut, r)
                fut.release()
                rows.append(row)
                in_flight[number]["rows"][r.replicate] = row
            store.commit(rows)
            for row in rows:
                done[row["run_key"]] = row
            for number in [n for n, st in in_flight.items() if len(st["rows"]) == len(seeds)]:
                tell(number)
            ask_more()
    finally:
        if futures:
            client.cancel([f for _, _, f in futures.values()], force=True)
