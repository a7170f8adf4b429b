"""Plots of sweeps, tuning studies and Sobol' indices (matplotlib, no GUI backend).

Each ``plot_*`` takes tables and returns a :class:`~swarmfield.viz.formation.PlotResult`-like
object holding ``figure`` and ``axes``; each ``write_*`` saves one atomically as a PNG.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from swarmfield.record.atomic import atomic_write

#: Metrics a sweep plot shows when the rows have them (first four found).
SWEEP_METRICS = (
    "time_to_converge_s",
    "final_band_error_rms_ft",
    "final_band_coverage_gap_max_deg",
    "final_angular_gap_max_deg",
    "final_min_separation_ft",
    "min_separation_ft",
    "final_centroid_to_goal_ft",
)


@dataclass
class Plot:
    """A figure and its axes."""

    figure: Figure
    axes: list[Any] = field(default_factory=list)


def _save(fig: Figure, path: Path, dpi: int = 110) -> Path:
    atomic_write(path, lambda p: fig.savefig(p, dpi=dpi, format="png"))
    return path


def _numeric(s: pd.Series) -> bool:
    return pd.api.types.is_numeric_dtype(s) and not pd.api.types.is_bool_dtype(s)


def plot_sweep(
    results: pd.DataFrame, keys: Sequence[str], metrics: Sequence[str] | None = None
) -> Plot:
    """Each metric against the first varied key: every run a dot, the median over the seeds
    a line (one line per value of the other keys, up to eight), error rows marked ×."""
    x = keys[0]
    if metrics is None:
        metrics = [m for m in SWEEP_METRICS if m in results and results[m].notna().any()][:4]
    metrics = list(metrics) or ["wall_time_s"]
    others = [k for k in keys[1:] if k in results]
    ok = results[results["status"] == "ok"]
    err = results[results["status"] != "ok"]
    fig = Figure(figsize=(4.2 * len(metrics), 3.6), layout="constrained")
    axes = [fig.add_subplot(1, len(metrics), k + 1) for k in range(len(metrics))]
    groups = list(ok.groupby(others, dropna=False)) if others else [((), ok)]
    many = len(groups) > 8
    for ax, metric in zip(axes, metrics, strict=True):
        for label, g in groups if not many else [((), ok)]:
            y = pd.to_numeric(g[metric], errors="coerce")
            ax.plot(g[x], y, "o", ms=3, alpha=0.45)
            if not many:
                med = y.groupby(g[x]).median()
                name = (
                    ", ".join(
                        f"{k}={v}" for k, v in zip(others, np.atleast_1d(label), strict=False)
                    )
                    or "median"
                )
                ax.plot(med.index, med.to_numpy(), "-", lw=1.6, label=name)
        missing = ok[pd.to_numeric(ok[metric], errors="coerce").isna()]
        lo = pd.to_numeric(ok[metric], errors="coerce").min()
        base = 0.0 if not np.isfinite(lo) else float(lo)
        if len(missing):
            ax.plot(
                missing[x], np.full(len(missing), base), "v", color="0.5", ms=5, label="no value"
            )
        if len(err):
            ax.plot(err[x], np.full(len(err), base), "x", color="crimson", ms=6, label="error")
        ax.set_xlabel(x)
        ax.set_title(metric, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    n_seeds = int(results["replicate"].max()) + 1 if "replicate" in results and len(results) else 0
    _suptitle(
        fig,
        f"sweep over {', '.join(keys)}: {len(results)} runs ({n_seeds} seeds per point, "
        f"{len(err)} errors)",
    )
    return Plot(fig, axes)


def write_sweep_plot(results: pd.DataFrame, keys: Sequence[str], path: Path) -> Path | None:
    """``sweep.png`` when the first varied key is numeric (None otherwise)."""
    if results.empty or not keys or keys[0] not in results or not _numeric(results[keys[0]]):
        return None
    return _save(plot_sweep(results, keys).figure, path)


def plot_search(
    study: pd.DataFrame, keys: Sequence[str], title: str = "", log: Sequence[str] = ()
) -> Plot:
    """A tuning study: the objective per trial (feasible •, infeasible ×, baseline ★) with
    the best so far, and the objective against each tuned key (log axes for ``log``)."""
    n = len(keys)
    fig = Figure(figsize=(5.0 + 3.0 * n, 3.8), layout="constrained")
    grid = fig.add_gridspec(1, n + 2)
    ax0 = fig.add_subplot(grid[0, :2])
    axes = [ax0] + [fig.add_subplot(grid[0, 2 + k]) for k in range(n)]
    s = study.sort_values("trial")
    feas = s[s["feasible"]]
    infeas = s[~s["feasible"]]
    ax0.plot(feas["trial"], feas["objective"], "o", ms=4, label="feasible")
    if len(infeas):
        obj = infeas["objective"].fillna(feas["objective"].max() if len(feas) else 0.0)
        ax0.plot(infeas["trial"], obj, "x", color="crimson", ms=5, label="infeasible")
    if len(feas):
        best = feas.set_index("trial")["objective"].cummin()
        best = best.reindex(s["trial"]).ffill()
        ax0.step(best.index, best.to_numpy(), where="post", color="k", lw=1.2, label="best so far")
    base = s[s["baseline"]]
    if len(base):
        ax0.axhline(
            float(base["objective"].iloc[0]),
            color="tab:orange",
            ls="--",
            lw=1,
            label="baseline (base scenario)",
        )
    ax0.set_xlabel("trial")
    ax0.set_ylabel("objective")
    ax0.grid(alpha=0.3)
    ax0.legend(fontsize=7)
    for ax, key in zip(axes[1:], keys, strict=True):
        ax.plot(feas[key], feas["objective"], "o", ms=4, alpha=0.7)
        if len(infeas):
            obj = infeas["objective"].fillna(feas["objective"].max() if len(feas) else 0.0)
            ax.plot(infeas[key], obj, "x", color="crimson", ms=5)
        if len(feas):
            b = feas.loc[feas["value"].idxmin()]
            ax.plot([b[key]], [b["objective"]], "*", color="k", ms=11)
        if len(base):
            ax.plot(base[key], base["objective"], "*", color="tab:orange", ms=11)
        ax.set_xlabel(key)
        if key in log:
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.grid(alpha=0.3)
    _suptitle(fig, title or "tuning study")
    return Plot(fig, axes)


def write_search_plot(study: pd.DataFrame, spec: Any, path: Path) -> Path | None:
    """``search.png`` of a tuning study (None when no trial completed)."""
    if study.empty:
        return None
    keys = [p.key for p in spec.params]
    terms = " + ".join(f"{t.weight:g}·{t.metric}" for t in spec.objective.terms)
    cons = ", ".join(_bound(c) for c in spec.objective.constraints)
    title = f"{spec.sampler} search, {len(study)} trials: minimise {terms}"
    if cons:
        title += f" subject to {cons}"
    log = [p.key for p in spec.params if p.log]
    return _save(plot_search(study, keys, title, log).figure, path)


def _bound(c: Any) -> str:
    if c.min is not None and c.max is not None:
        return f"{c.min:g} ≤ {c.metric} ≤ {c.max:g}"
    return f"{c.metric} ≥ {c.min:g}" if c.min is not None else f"{c.metric} ≤ {c.max:g}"


def plot_sobol(indices: pd.DataFrame, *, conf_level: float = 0.95, n: int | None = None) -> Plot:
    """Sobol' indices: one panel per metric, S1 and ST bars per parameter with their
    confidence intervals."""
    metrics = list(dict.fromkeys(indices["metric"]))
    fig = Figure(figsize=(4.4 * len(metrics), 3.8), layout="constrained")
    axes = [fig.add_subplot(1, len(metrics), k + 1) for k in range(len(metrics))]
    for ax, metric in zip(axes, metrics, strict=True):
        t = indices[indices["metric"] == metric]
        pos = np.arange(len(t))
        w = 0.38
        ax.bar(pos - w / 2, t["S1"], w, yerr=t["S1_conf"], capsize=3, label="first order S1")
        ax.bar(pos + w / 2, t["ST"], w, yerr=t["ST_conf"], capsize=3, label="total ST")
        ax.set_xticks(pos, [p.split(".")[-1] for p in t["param"]], rotation=30, fontsize=8)
        ax.axhline(0.0, color="k", lw=0.6)
        lo = float(np.nanmin((t["S1"] - t["S1_conf"]).to_numpy(), initial=0))
        hi = float(np.nanmax((t["ST"] + t["ST_conf"]).to_numpy(), initial=0))
        ax.set_ylim(min(-0.1, lo - 0.05), max(1.05, hi + 0.05))
        ax.set_title(metric, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=7)
    axes[0].set_ylabel(f"Sobol' index ({conf_level:.0%} CI)")
    size = f", N = {n}" if n else ""
    _suptitle(fig, f"Sobol' sensitivity indices{size}")
    return Plot(fig, axes)


def write_sobol_plot(
    indices: pd.DataFrame, path: Path, *, conf_level: float = 0.95, n: int | None = None
) -> Path | None:
    """``sobol.png`` (None when there are no indices)."""
    if indices.empty:
        return None
    return _save(plot_sobol(indices, conf_level=conf_level, n=n).figure, path)


def _suptitle(fig: Figure, text: str, fontsize: float = 10.0) -> None:
    """The figure's title, wrapped to its width (a long objective would be cut off)."""
    per_line = max(20, int(0.9 * fig.get_figwidth() * 72.0 / (0.6 * fontsize)))
    fig.suptitle(textwrap.fill(text, per_line), fontsize=fontsize)
