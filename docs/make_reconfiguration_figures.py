"""Make the figures and tables of docs/reconfiguration.md.

    .venv/bin/python docs/make_reconfiguration_figures.py [NAME ...]
    .venv/bin/python docs/make_reconfiguration_figures.py --sweep

Runs each ``reconfigure-*`` preset (and the acceptance scenario of docs/reconfiguration.md)
into a temporary directory, measures recovery with :mod:`swarmfield.recovery` and writes
``docs/figures/reconfigure-NAME.png``; prints the recovery table of each as Markdown.
``--sweep`` prints the table comparing choices of ``avoidance.auto_fraction``.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from swarmfield.recovery import recovery_metrics, recovery_series, timeline  # noqa: E402
from swarmfield.run import run  # noqa: E402
from swarmfield.scenario.load import preset_path, read_file  # noqa: E402

FIGURES = Path(__file__).parent / "figures"


def acceptance() -> dict:
    """The acceptance scenario: paper-circle with D = "auto" (f = 0.9), loss of 2, addition of 3,
    then d_c raised to 15 ft."""
    d = read_file(preset_path("paper-circle"))
    d.update(name="reconfigure-acceptance", duration=80.0)
    d["description"] = "paper-circle, D auto: 2 lost at 20 s, 3 added at 40 s, d_c = 15 ft at 60 s"
    d["avoidance"]["distance"] = "auto"
    d["events"] = [
        {"at": 20.0, "remove": [3, 7]},
        {"at": 40.0, "add": {"count": 3, "positions": [[25.0, 0.0], [-25.0, 0.0], [0.0, 25.0]]}},
        {"at": 60.0, "set": {"formation.d_c": 15.0}},
    ]
    return d


SCENARIOS = {
    "loss": "reconfigure-loss",
    "add": "reconfigure-add",
    "scatter": "reconfigure-scatter",
    "resize": "reconfigure-resize",
    "shape": "reconfigure-shape",
    "acceptance": acceptance,
}


def figure(res, series, rec, title: str):
    """Snapshots before each event and at the end (top), recovery series (bottom)."""
    traj, ref = res.trajectory(), res.reference()
    times = [e["at_s"] for e in rec["events"]]
    t_end = float(series.index.max())
    snaps = [t - res.scenario.record_every for t in times] + [t_end]
    fig = plt.figure(figsize=(11, 6.6), layout="constrained")
    grid = fig.add_gridspec(3, len(snaps), height_ratios=[1.25, 1, 1])
    ref_t = ref.set_index("t")
    for k, ts in enumerate(snaps):
        ax = fig.add_subplot(grid[0, k])
        t_near = float(series.index[np.argmin(np.abs(series.index.to_numpy() - ts))])
        span = traj[(traj.t > t_near - 3.0) & (traj.t <= t_near + 1e-9)]
        for _, g in span.groupby("robot"):
            g = g[g.alive]
            ax.plot(g.x, g.y, lw=0.6, color="0.7")
        now = traj[np.isclose(traj.t, t_near)]
        ax.scatter(now.x[now.alive], now.y[now.alive], s=14, color="C0", zorder=3)
        ax.scatter(now.x[~now.alive], now.y[~now.alive], s=14, marker="x", color="C3", zorder=3)
        c = ref_t.loc[t_near]
        r = series.loc[t_near, "ring_radius_target_ft"]
        _band(ax, c, r, res, t_near)
        ax.set_aspect("equal")
        ax.set_title(f"t = {t_near:.1f} s", fontsize=9)
        ax.tick_params(labelsize=7)
    axes = [fig.add_subplot(grid[1, :]), fig.add_subplot(grid[2, :])]
    axes[0].plot(series.index, series.band_error_ft, color="C0", lw=1, label="band error (ft)")
    axes[0].axhline(rec["band_tolerance_ft"], color="C0", ls=":", lw=0.8)
    sep = series.min_separation_ft.replace(np.inf, np.nan)
    axes[0].plot(series.index, sep, color="C2", lw=1, label="min separation (ft)")
    axes[0].axhline(2.0, color="C2", ls=":", lw=0.8)
    axes[0].set_ylim(0, max(12.0, float(np.nanmax(sep.to_numpy()[series.index > 5])) + 1))
    axes[1].semilogy(series.index, series.gap_ratio.clip(upper=100), color="C1", lw=1)
    axes[1].axhline(rec["gap_ratio_tolerance"], color="C1", ls=":", lw=0.8)
    axes[1].set_ylabel("largest / smallest gap", fontsize=8)
    axes[1].set_xlabel("t (s)")
    for ax in axes:
        for e in rec["events"]:
            ax.axvline(e["at_s"], color="k", lw=0.8)
            if e["recovered"]:
                ax.axvspan(e["at_s"], e["at_s"] + e["recovery_time_s"], color="0.85", lw=0)
        ax.set_xlim(0, t_end)
        ax.tick_params(labelsize=8)
    axes[0].set_ylabel("ft", fontsize=8)
    axes[0].legend(fontsize=8, loc="upper right")
    fig.suptitle(title, fontsize=10)
    return fig


def _band(ax, c, r, res, t):
    """The band ρ = r* of the formation in force at ``t``, drawn in the world frame."""
    from swarmfield.recovery import timeline as tl
    from swarmfield.scenario.build import build_formation

    params = res.scenario
    for ta, _, p in tl(res.scenario):
        if ta <= t + 1e-9:
            params = p
    w = np.asarray(build_formation(params).widths[:2])
    s = np.sqrt(w / w.min())
    th = np.linspace(0, 2 * np.pi, 200)
    local = np.stack([r * np.cos(th) / s[0], r * np.sin(th) / s[1]], axis=1)
    h = float(c["heading"])
    rot = np.array([[np.cos(h), -np.sin(h)], [np.sin(h), np.cos(h)]])
    xy = local @ rot.T + [c["center_x"], c["center_y"]]
    ax.plot(xy[:, 0], xy[:, 1], color="C1", lw=0.8, ls="--")


def table(rec) -> str:
    head = (
        "| t (s) | event | robots after | r* (ft) | recovery (s) | peak band error (ft) "
        "| peak gap ratio | min separation (ft) | final radius error (ft) | final gap ratio |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for e in rec["events"]:
        t = f"{e['recovery_time_s']:.1f}" if e["recovered"] else "not recovered"
        peak = e["peak_gap_ratio"]
        rows.append(
            f"| {e['at_s']:.0f} | {e['kind']} | {e['alive_count']} "
            f"| {e['ring_radius_target_ft']:.2f} | {t} | {e['peak_band_error_ft']:.2f} "
            f"| {'∞' if peak is None else f'{peak:.3g}'} | {e['min_separation_ft']:.2f} "
            f"| {e['final_radius_error_ft']:+.2f} | {e['final_gap_ratio']:.2f} |"
        )
    return head + "\n".join(rows)


def _recover(sc: dict) -> list[dict]:
    with tempfile.TemporaryDirectory() as tmp:
        res = run(sc, Path(tmp) / "run", plots=False)
        m = recovery_metrics(res.trajectory(), res.reference(), res.scenario, res.ring_radius)
    return m["recovery"]["events"]


def sweep() -> None:
    """Recovery for auto_fraction f = 0.9, 0.95, 1.0 (and the arc-length D of before)."""
    from swarmfield import engine

    chord = engine.Model.avoidance_distance

    def arc(self, n_alive):  # the first "auto": f x perimeter / n, no chord correction
        return self.auto_fraction * engine.band_perimeter(self.formation) / max(n_alive, 1)

    cases = {
        "acceptance (10 → 8 → 11, d_c 15)": acceptance(),
        "few (10 → 4 → 3)": {
            **acceptance(),
            "duration": 60.0,
            "events": [{"at": 20.0, "remove": [0, 1, 2, 3, 4, 5]}, {"at": 40.0, "remove": [6]}],
        },
    }
    print("| case | D | f | recovery per event (s) | final gap ratio | final radius error (ft) |")
    print("|---|---|---|---|---|---|")
    for name, sc in cases.items():
        for rule, fn, fractions in (("chord", chord, (0.9, 0.95, 1.0)), ("arc", arc, (0.9, 0.95))):
            engine.Model.avoidance_distance = fn
            try:
                for f in fractions:
                    sc["avoidance"] = {**sc["avoidance"], "auto_fraction": f}
                    ev = _recover(sc)
                    rec = ", ".join(
                        "—" if e["recovery_time_s"] is None else f"{e['recovery_time_s']:.1f}"
                        for e in ev
                    )
                    ratio = ", ".join(f"{e['final_gap_ratio']:.2f}" for e in ev)
                    err = ", ".join(f"{e['final_radius_error_ft']:+.2f}" for e in ev)
                    print(f"| {name} | {rule} | {f} | {rec} | {ratio} | {err} |", flush=True)
            finally:
                engine.Model.avoidance_distance = chord


def main(names: list[str]) -> None:
    if names == ["--sweep"]:
        sweep()
        return
    FIGURES.mkdir(parents=True, exist_ok=True)
    for key in names or list(SCENARIOS):
        source = SCENARIOS[key]
        sc = source() if callable(source) else source
        with tempfile.TemporaryDirectory() as tmp:
            res = run(sc, Path(tmp) / "run", plots=False)
            traj, ref = res.trajectory(), res.reference()
            rec = recovery_metrics(traj, ref, res.scenario, res.ring_radius)["recovery"]
            series = recovery_series(traj, ref, res.scenario)
            assert timeline(res.scenario)
            fig = figure(res, series, rec, f"{res.scenario.name}: {res.scenario.description}")
            out = FIGURES / f"reconfigure-{key}.png"
            fig.savefig(out, dpi=80)
            plt.close(fig)
        print(f"### {res.scenario.name}  ({out.name}, {out.stat().st_size // 1024} KB)\n")
        print(table(rec) + "\n", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
