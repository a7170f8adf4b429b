"""Figures and numbers of docs/decentralised.md.

Run from the repository root after the two sweeps (each a few minutes on 2 cores)::

    swarmfield sweep examples/sweep-decentralised-circle.toml \
        --out runs/sweep-decentralised-circle --workers 2
    swarmfield sweep examples/sweep-decentralised-trajectory.toml \
        --out runs/sweep-decentralised-trajectory --workers 2
    python docs/make_decentralised_figures.py

It draws ``docs/figures/decentralised-degradation.png`` from the sweeps' ``results.parquet``,
prints the breaking point of each factor, runs the three decentralised presets into
``runs/decentralised/NAME`` (unless there already) and copies their ``formation.png`` and
``metrics.png`` to ``docs/figures/decentralised-NAME-*.png``, and prints their numbers.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "figures"
SWEEPS = {
    "circle": ROOT / "runs" / "sweep-decentralised-circle" / "results.parquet",
    "trajectory": ROOT / "runs" / "sweep-decentralised-trajectory" / "results.parquet",
}
FACTORS = (
    ("sensing.range", "range (ft)"),
    ("sensing.noise", "noise (ft)"),
    ("sensing.delay", "delay (s)"),
    ("sensing.loss", "loss"),
)
#: (column, panel label, log scale)
METRICS = (
    ("final_band_error_rms_ft", "band error rms (ft)", True),
    ("final_angular_gap_cv", "gap CV (std/mean)", False),
    ("final_center_estimate_error_max_ft", "centre-estimate error, max (ft)", True),
    ("final_min_separation_ft", "min separation (ft)", False),
)
#: What "broken" means for a point (the mean over its seeds): the formation's band error
#: (ft), the robots' estimate of the centre (ft), and the closest approach in the final window
#: of any of its runs (ft; over the whole run it is set by the random start).
BAND_BROKEN_FT = 1.0
ESTIMATE_BROKEN_FT = 1.0
CONTACT_FT = 1.0
PRESETS = ("decentralised-circle", "decentralised-trajectory", "leader-follower")


def factor_rows(df: pd.DataFrame, key: str) -> pd.DataFrame:
    """The rows of the one-factor-at-a-time design that vary ``key`` (the baseline included):
    every other factor at its baseline value."""
    base = df[df["point"] == 0].iloc[0]
    others = [k for k, _ in FACTORS if k != key]
    keep = np.ones(len(df), dtype=bool)
    for k in others:
        keep &= np.isclose(df[k].to_numpy(float), float(base[k]))
    return df[keep].sort_values(key)


def per_level(rows: pd.DataFrame, key: str) -> pd.DataFrame:
    """Mean, min and max over the seeds of each metric, per level of ``key``; ``converged``
    the runs whose band settled."""
    g = rows.groupby(key)
    cols = [m for m, _, _ in METRICS] + ["min_separation_ft"]
    out = g[cols].agg(["mean", "min", "max"])
    out["converged", ""] = g["time_to_converge_s"].apply(lambda s: int(s.notna().sum()))
    out["runs", ""] = g.size()
    return out


def breaking_point(levels: pd.DataFrame, baseline: float) -> tuple[float | None, str]:
    """The first level, moving away from the baseline, at which the formation breaks, and
    why: band error (mean over the seeds) > 1 ft, centre estimate > 1 ft, a contact
    (closest approach in the final window < 1 ft in some run), or most of its runs never
    settled (``time_to_converge_s`` None)."""
    xs = levels.index.to_numpy(float)
    order = sorted(xs, key=lambda x: abs(x - baseline))
    for x in order:
        row = levels.loc[x]
        why = []
        if row[("final_band_error_rms_ft", "mean")] > BAND_BROKEN_FT:
            why.append(f"band error {row[('final_band_error_rms_ft', 'mean')]:.2g} ft")
        est = row[("final_center_estimate_error_max_ft", "mean")]
        if np.isfinite(est) and est > ESTIMATE_BROKEN_FT:
            why.append(f"estimate error {est:.2g} ft")
        if row[("final_min_separation_ft", "min")] < CONTACT_FT:
            why.append(f"contact ({row[('final_min_separation_ft', 'min')]:.2g} ft)")
        runs, settled = int(row[("runs", "")]), int(row[("converged", "")])
        if 2 * settled < runs:
            why.append(f"{runs - settled} of {runs} unsettled")
        if why:
            return float(x), ", ".join(why)
    return None, "none in the range swept"


def degradation_figure(data: dict[str, pd.DataFrame]) -> list[str]:
    """Draw the 4 × 4 figure (metric × factor); return the breaking-point table's lines."""
    fig = Figure(figsize=(13.0, 11.0), layout="constrained")
    axes = fig.subplots(len(METRICS), len(FACTORS))
    lines = [
        "| scenario | factor | baseline | breaks at | why | runs settled, per level |",
        "|---|---|---|---|---|---|",
    ]
    for j, (key, xlabel) in enumerate(FACTORS):
        for name, df in data.items():
            color = "C0" if name == "circle" else "C3"
            rows = factor_rows(df, key)
            lv = per_level(rows, key)
            base = float(df[df["point"] == 0].iloc[0][key])
            # Range: the values themselves (each scenario has its own); the other factors share
            # their levels, drawn as categories (0 sits beside 0.01).
            numeric = key == "sensing.range"
            x = lv.index.to_numpy(float) if numeric else np.arange(len(lv))
            for i, (col, ylabel, log) in enumerate(METRICS):
                ax = axes[i, j]
                mean = lv[(col, "mean")].to_numpy(float)
                lo, hi = lv[(col, "min")].to_numpy(float), lv[(col, "max")].to_numpy(float)
                ax.plot(x, mean, "o-", color=color, lw=1.2, ms=3, label=name)
                ax.fill_between(x, lo, hi, color=color, alpha=0.15, lw=0)
                if col == "final_min_separation_ft":
                    whole = lv[("min_separation_ft", "min")].to_numpy(float)
                    ax.plot(x, whole, ":", color=color, lw=1.0, label=f"{name}: whole run, min")
                if log:
                    ax.set_yscale("log", nonpositive="mask")
                    ax.yaxis.set_minor_formatter(NullFormatter())
                if not numeric:
                    ax.set_xticks(x, [f"{v:g}" for v in lv.index], fontsize=7)
                ax.tick_params(labelsize=7)
                if j == 0:
                    ax.set_ylabel(ylabel, fontsize=8)
                if i == len(METRICS) - 1:
                    ax.set_xlabel(xlabel, fontsize=8)
            at, why = breaking_point(lv, base)
            settled = "/".join(str(int(v)) for v in lv[("converged", "")])
            lines.append(
                f"| {name} | {key} | {base:g} | {'–' if at is None else f'{at:g}'} | {why} "
                f"| {settled} |"
            )
            if at is not None:
                k = at if numeric else int(np.flatnonzero(np.isclose(lv.index, at))[0])
                for i in range(len(METRICS)):
                    axes[i, j].axvline(k, color=color, ls="--", lw=0.7, alpha=0.6)
    for ax in axes[0]:
        ax.axhline(BAND_BROKEN_FT, color="0.5", ls=":", lw=0.8)
    for ax in axes[2]:
        ax.axhline(ESTIMATE_BROKEN_FT, color="0.5", ls=":", lw=0.8)
    for ax in axes[3]:
        ax.axhline(CONTACT_FT, color="0.5", ls=":", lw=0.8)
    axes[0, 0].legend(fontsize=7)
    axes[3, 0].legend(fontsize=6)
    fig.suptitle(
        "Degradation, one factor at a time (mean over 3 starts, band: min to max; "
        "dashed: the breaking point)",
        fontsize=10,
    )
    out = FIGURES / "decentralised-degradation.png"
    fig.savefig(out, dpi=90)
    print(f"wrote {out.relative_to(ROOT)}")
    return lines


def presets() -> list[str]:
    """Run the three presets (once), copy their figures, return the numbers' table lines."""
    from swarmfield.result import Result
    from swarmfield.run import run

    keys = (
        ("final_band_error_rms_ft", "band error rms (ft)"),
        ("final_angular_gap_ratio_max", "gap ratio"),
        ("final_min_separation_ft", "min sep., final (ft)"),
        ("min_separation_ft", "min sep., run (ft)"),
        ("time_to_converge_s", "band settled (s)"),
        ("center_estimate_within_1ft_s", "estimates within 1 ft from (s)"),
        ("final_center_estimate_error_max_ft", "estimate error, final (ft)"),
    )
    lines = [
        "| preset | " + " | ".join(h for _, h in keys) + " |",
        "|---|" + "---|" * len(keys),
    ]
    for name in PRESETS:
        d = ROOT / "runs" / "decentralised" / name
        if not (d / "metrics.json").is_file():
            run(name, d, force=True)
        res = Result(d)
        m = res.metrics
        for fig in ("formation", "metrics"):
            shutil.copyfile(d / f"{fig}.png", FIGURES / f"decentralised-{name}-{fig}.png")

        def fmt(v):
            return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.3g}"

        lines.append(f"| {name} | " + " | ".join(fmt(m.get(k)) for k, _ in keys) + " |")
        for h in m.get("leader_handovers", []):
            print(f"{name}: handover {h}")
    return lines


def main() -> None:
    data = {name: pd.read_parquet(p) for name, p in SWEEPS.items()}
    for name, df in data.items():
        ok = (df["status"] == "ok").sum()
        print(f"{name}: {len(df)} runs ({ok} ok), {df['wall_time_s'].sum():.0f} s of run time")
    print("\n".join(degradation_figure(data)))
    print()
    print("\n".join(presets()))


if __name__ == "__main__":
    main()
