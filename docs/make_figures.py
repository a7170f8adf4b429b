"""Regenerate every figure and table of docs/reproduction.md and docs/paper-notes.md.

    .venv/bin/python docs/make_figures.py                 # presets, figures, Done-when checks
    .venv/bin/python docs/make_figures.py --variants      # + the erratum/choice comparisons
    .venv/bin/python docs/make_figures.py --seeds 8       # + seed sensitivity (seeds 1..8)

Each paper preset is run exactly as a user would, ``swarmfield run PRESET --out DIR`` (timed),
into ``--runs`` (default ``runs/paper``). The Done-when numbers of docs/reproduction.md are then
computed from ``DIR/trajectory`` and ``DIR/reference`` only. Figures go to ``docs/figures/``
(PNG, dpi 90); the tables are printed and written to ``docs/figures/tables.md``, replacing only
the sections this run made (a run without ``--variants`` keeps the committed "Variants"
sections). Exits 1 if a check fails. Run with another Python (``python docs/make_figures.py``),
it restarts itself with the repository's ``.venv/bin/python`` when that exists.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


def _ensure_environment() -> None:
    """Restart under the repository's virtual environment when swarmfield cannot be imported
    here (``python docs/make_figures.py`` with a system Python); else say what to run."""
    try:
        import matplotlib  # noqa: F401
        import numpy  # noqa: F401

        import swarmfield  # noqa: F401
    except ImportError as exc:
        venv = Path(__file__).resolve().parent.parent / ".venv" / "bin" / "python"
        if venv.is_file() and not os.environ.get("SWARMFIELD_DOCS_REEXEC"):
            os.environ["SWARMFIELD_DOCS_REEXEC"] = "1"
            os.execv(str(venv), [str(venv), str(Path(__file__).resolve()), *sys.argv[1:]])
        sys.exit(
            f"{Path(__file__).name}: cannot import {exc.name!r} with {sys.executable}; install "
            'swarmfield first (python3 -m venv .venv && .venv/bin/pip install -e ".[test]") '
            "and run .venv/bin/python docs/make_figures.py"
        )


if __name__ == "__main__":
    _ensure_environment()

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from swarmfield.fields.formation import FormationParams  # noqa: E402
from swarmfield.fields.limiting import n_perp, s_in, s_out  # noqa: E402
from swarmfield.metrics import axis_to_track_deg, principal_axes, track_errors  # noqa: E402
from swarmfield.result import Result  # noqa: E402
from swarmfield.run import run  # noqa: E402
from swarmfield.scenario.load import load_scenario  # noqa: E402
from swarmfield.viz.fieldplot import plot_scenario_field  # noqa: E402

DOCS = Path(__file__).resolve().parent
FIGURES = DOCS / "figures"
DPI = 90
PRESETS = (
    "paper-circle",
    "paper-trajectory",
    "paper-trajectory-nolimit",
    "paper-obstacles",
    "paper-literal",
)
FIGURE_OF = {
    "paper-circle": "fig4-circle",
    "paper-literal": "fig4-literal",
    "paper-trajectory": "fig5-trajectory",
    "paper-trajectory-nolimit": "fig6-nolimit",
    "paper-obstacles": "fig7-obstacles",
}
#: "After convergence" measured without the scenario: 10 s after the centre starts to move.
SETTLED_S = 15.0
#: The whole band (Figs. 5 and 7): over the last BAND_WINDOW_S every robot within BAND_TOL of
#: r*, and no gap between neighbours on it wider than GAP_FACTOR times the even spacing.
BAND_WINDOW_S = 10.0
BAND_TOL = 0.15
GAP_FACTOR = 2.5

#: (label, preset, overrides): the comparisons quoted in docs/paper-notes.md.
VARIANTS = (
    ("as shipped", "paper-trajectory", []),
    ("dt = 0.01 s", "paper-trajectory", ["dt=0.01"]),
    ('gradient = "unit"', "paper-trajectory", ['formation.gradient="unit"']),
    ('gradient = "radial"', "paper-trajectory", ['formation.gradient="radial"']),
    ("attraction.gain = 0.2", "paper-trajectory", ["attraction.gain=0.2"]),
    ("attraction.gain = 1", "paper-trajectory", ["attraction.gain=1.0"]),
    (
        "spawn: random disc r = 25 ft",
        "paper-trajectory",
        ['swarm.spawn={kind="uniform_disc",center=[0.0,0.0],radius=25.0}'],
    ),
    ('eq. (16) literal: inner = "s_attract"', "paper-trajectory", ['formation.inner="s_attract"']),
    ("avoidance.distance = 3", "paper-trajectory", ["avoidance.distance=3.0"]),
    ('path.attract = "always"', "paper-trajectory", ['path.attract="always"']),
    ("Fig. 6 as shipped", "paper-trajectory-nolimit", []),
    ("Fig. 6, avoidance.distance = 3", "paper-trajectory-nolimit", ["avoidance.distance=3.0"]),
    ('Fig. 6, gradient = "unit"', "paper-trajectory-nolimit", ['formation.gradient="unit"']),
    ("point robots, scaled", "paper-trajectory", ['swarm.vehicle="point"', "vehicle={}"]),
    (
        "point robots, unit",
        "paper-trajectory",
        ['swarm.vehicle="point"', "vehicle={}", 'formation.gradient="unit"'],
    ),
    (
        "point robots, radial",
        "paper-trajectory",
        ['swarm.vehicle="point"', "vehicle={}", 'formation.gradient="radial"'],
    ),
)

#: (label, preset, overrides): one erratum switch of paper-circle flipped to the printed form.
CIRCLE_VARIANTS = (
    ("as shipped (corrected)", "paper-circle", []),
    ('(2) gradient = "raw"', "paper-circle", ['formation.gradient="raw"']),
    ('(4) n_perp = "literal"', "paper-circle", ['formation.n_perp="literal"']),
    ('(6) perp = "literal"', "paper-circle", ['formation.perp="literal"']),
    ("(9) avoidance.distance = d_c = 10", "paper-circle", ["avoidance.distance=10.0"]),
    (
        "(10) toward, eq. (10) magnitude",
        "paper-circle",
        ['avoidance.direction="toward"', 'avoidance.shape="gradient"'],
    ),
    (
        "(7) normal literal, eq. (10) magnitude",
        "paper-circle",
        ['avoidance.normal="literal"', 'avoidance.shape="gradient"'],
    ),
    ('(25) heading_setpoint = "literal"', "paper-circle", ['vehicle.heading_setpoint="literal"']),
    ("Table I: alpha_out = alpha_B = 0.001", "paper-circle", ["formation.alpha_out=0.001"]),
    ("Table I: alpha_in = alpha_B = 0.001", "paper-circle", ["formation.alpha_in=0.001"]),
    ("all printed: paper-literal", "paper-literal", []),
)
CIRCLE_KEYS = (
    ("final_ring_radius_mean_ft", "ring radius (ft)"),
    ("final_ring_radius_std_ft", "radius std (ft)"),
    ("final_band_fraction", "in band"),
    ("final_angular_gap_min_deg", "min gap (°)"),
    ("final_angular_gap_max_deg", "max gap (°)"),
    ("min_separation_ft", "min sep. (ft)"),
    ("final_same_circling_direction", "one direction"),
)


# -- the Done-when numbers, from D/trajectory and D/reference only ----------------------------


def done_when(run_dir: Path, settled: float = SETTLED_S) -> dict[str, float]:
    """Separation over every frame; path tracking, shape and distance over t >= settled."""
    res = Result(run_dir)
    traj, ref = res.trajectory(), res.reference()
    r = ref.set_index("t")
    out = {"min_separation_ft": math.inf, "cross_track_max_ft": 0.0, "cross_excess_ft": -math.inf}
    out.update(shape_ratio_min=math.inf, long_axis_min_deg=math.inf)
    dist = []
    for t, g in traj[traj["alive"]].groupby("t", sort=True):
        xy = g[["x", "y"]].to_numpy()
        d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        out["min_separation_ft"] = min(out["min_separation_ft"], float(d.min()))
        if t < settled - 1e-9:
            continue
        row = r.loc[t]
        c, h = np.array([row["center_x"], row["center_y"]]), float(row["heading"])
        local = np.array([track_errors(p, c, h) for p in xy])
        cross = float(local[:, 1].mean())
        width = float(local[:, 1].max() - local[:, 1].min())
        out["cross_track_max_ft"] = max(out["cross_track_max_ft"], abs(cross))
        out["cross_excess_ft"] = max(out["cross_excess_ft"], abs(cross) - max(2.0, 0.1 * width))
        a, b, ang = principal_axes(local)
        out["shape_ratio_min"] = min(out["shape_ratio_min"], a / b)
        out["long_axis_min_deg"] = min(out["long_axis_min_deg"], axis_to_track_deg(ang))
        dist.append(float(np.mean(np.hypot(local[:, 0], local[:, 1]))))
    out["center_distance_mean_ft"] = float(np.mean(dist)) if dist else math.nan
    last = traj[(traj["t"] == traj["t"].max()) & traj["alive"]]
    out["end_centroid"] = last[["x", "y"]].to_numpy().mean(axis=0)
    out["min_clearance_ft"] = float(traj["clearance"].min())
    out["finite"] = bool(np.isfinite(traj[["x", "y", "heading", "speed"]].to_numpy()).all())
    return out


def band_share(run_dir: Path, band_of: Path) -> float:
    """Share of the robot-frames of the last BAND_WINDOW_S of ``run_dir`` within BAND_TOL of
    the band of the run ``band_of`` (paper-trajectory's band for Fig. 6, which has none)."""
    res, shape = Result(run_dir), Result(band_of)
    traj, ref = res.trajectory(), res.reference().set_index("t")
    f = shape.scenario.formation
    w = np.array([f.alpha, f.beta])
    scale = np.sqrt(w / w.min()) if f.radius == "elliptical" else np.ones(2)
    r_star = float(shape.reference()["ring_radius"].iloc[-1])
    t_end = float(traj["t"].max())
    live = traj[traj["alive"] & (traj["t"] >= t_end - BAND_WINDOW_S - 1e-9)]
    near = 0
    for t, g in live.groupby("t", sort=True):
        row = ref.loc[t]
        c, h = np.array([row["center_x"], row["center_y"]]), float(row["heading"])
        local = np.array([track_errors(p, c, h) for p in g[["x", "y"]].to_numpy()]) * scale
        rho = np.hypot(local[:, 0], local[:, 1])
        near += int((np.abs(rho - r_star) <= BAND_TOL * r_star).sum())
    return near / len(live)


def band_rows(name: str, run_dir: Path) -> list[tuple[str, str, str, bool]]:
    """The whole-band checks of Figs. 5 and 7 from ``metrics.json``."""
    m = Result(run_dir).metrics
    within, gap = m["final_band_within_15pct_fraction"], m["final_band_coverage_gap_max_deg"]
    limit = GAP_FACTOR * 360.0 / m["final_alive_count"]
    return [
        (
            name,
            f"every robot within 15 % of the band, last {BAND_WINDOW_S:g} s",
            f"least share {fmt(within)}",
            within is not None and within >= 1.0,
        ),
        (
            name,
            f"largest gap on the band ≤ {GAP_FACTOR:g} × even ({limit:g}°), last "
            f"{BAND_WINDOW_S:g} s",
            f"{gap:.1f}°" if gap is not None else "—",
            gap is not None and gap <= limit,
        ),
    ]


def checks(runs: dict[str, Path], wall: dict[str, float]) -> list[tuple[str, str, str, bool]]:
    """(preset, check, measured, passed) for the Done-when list of docs/reproduction.md."""
    rows = []
    for name in PRESETS:
        rows.append(
            (name, "`swarmfield run` wall time < 30 s", f"{wall[name]:.1f} s", wall[name] < 30)
        )
    tr = done_when(runs["paper-trajectory"])
    m_tr = Result(runs["paper-trajectory"]).metrics
    tc = m_tr["time_to_converge_s"]
    tr_c = done_when(runs["paper-trajectory"], tc if tc is not None else math.inf)
    for label, n in ((f"t ≥ {SETTLED_S:g} s", tr), (f"t ≥ t_conv = {tc} s", tr_c)):
        rows += [
            (
                "paper-trajectory",
                f"centroid cross-track ≤ max(2 ft, 10 % of width), {label}",
                f"max {n['cross_track_max_ft']:.2f} ft (excess {n['cross_excess_ft']:.2f} ft)",
                n["cross_excess_ft"] <= 0,
            ),
            (
                "paper-trajectory",
                f"principal-axis ratio ≥ 2, {label}",
                f"min {n['shape_ratio_min']:.2f}",
                n["shape_ratio_min"] >= 2,
            ),
            (
                "paper-trajectory",
                f"long axis across the path (α > β), {label}",
                f"min {n['long_axis_min_deg']:.1f}° from the track",
                n["long_axis_min_deg"] >= 60,
            ),
        ]
    rows.append(
        (
            "paper-trajectory",
            "min separation ≥ 1 ft (whole run)",
            f"{tr['min_separation_ft']:.2f} ft",
            tr["min_separation_ft"] >= 1,
        )
    )
    rows += band_rows("paper-trajectory", runs["paper-trajectory"])
    nl = done_when(runs["paper-trajectory-nolimit"])
    share = band_share(runs["paper-trajectory-nolimit"], runs["paper-trajectory"])
    rows += [
        (
            "paper-trajectory-nolimit",
            f"within 15 % of paper-trajectory's band ≤ 80 % of the last {BAND_WINDOW_S:g} s",
            f"{share:.0%} of robot-frames",
            share <= 0.8,
        ),
        (
            "paper-trajectory-nolimit",
            "min separation > 0.5 ft (whole run)",
            f"{nl['min_separation_ft']:.2f} ft",
            nl["min_separation_ft"] > 0.5,
        ),
    ]
    ob = done_when(runs["paper-obstacles"])
    sc = Result(runs["paper-obstacles"]).scenario
    traj = Result(runs["paper-obstacles"]).trajectory()
    xy = traj[["x", "y"]].to_numpy()
    inside = min(float((np.hypot(*(xy - o.center).T) - o.radius).min()) for o in sc.obstacles)
    goal = Result(runs["paper-obstacles"]).reference()[["center_x", "center_y"]].to_numpy()[-1]
    end = float(np.hypot(*(ob["end_centroid"] - goal)))
    rows += [
        (
            "paper-obstacles",
            "no robot inside an obstacle (every frame)",
            f"least clearance {min(inside, ob['min_clearance_ft']):.2f} ft",
            min(inside, ob["min_clearance_ft"]) > 0,
        ),
        (
            "paper-obstacles",
            "min separation ≥ 1 ft (whole run)",
            f"{ob['min_separation_ft']:.2f} ft",
            ob["min_separation_ft"] >= 1,
        ),
        (
            "paper-obstacles",
            f"centroid ends within 5 ft of the centre ({goal[0]:g}, {goal[1]:g})",
            f"{end:.2f} ft",
            end <= 5,
        ),
    ]
    rows += band_rows("paper-obstacles", runs["paper-obstacles"])
    lit = done_when(runs["paper-literal"], 0.0)
    m_lit = Result(runs["paper-literal"]).metrics
    rows.append(
        (
            "paper-literal",
            "runs, no NaN; metrics show what happens",
            f"finite: {lit['finite']}; min separation {m_lit['min_separation_ft']:.1e} ft; "
            f"in band {m_lit['final_band_fraction']:.0%}",
            lit["finite"] and m_lit["complete"],
        )
    )
    return rows


# -- figures ----------------------------------------------------------------------------------


def save(fig: Figure, name: str) -> Path:
    path = FIGURES / f"{name}.png"
    fig.savefig(path, dpi=DPI, format="png", bbox_inches="tight")
    return path


def preset_figures(runs: dict[str, Path]) -> None:
    for name, fig_name in FIGURE_OF.items():
        res = Result(runs[name])
        save(res.plot_snapshots().figure, fig_name)
    save(Result(runs["paper-trajectory"]).plot_metrics().figure, "fig5-metrics")
    save(Result(runs["paper-obstacles"]).plot_metrics().figure, "fig7-metrics")


def fig1() -> None:
    """Fig. 1 a-c (paper-circle: in, out, perp) and the trajectory ellipse's total field."""
    fig = Figure(figsize=(15.0, 4.6), layout="constrained")
    axs = fig.subplots(1, 3)
    for ax, term, what in zip(
        axs,
        ("in", "out", "perp"),
        ("(a) toward the centre: S_in·d", "(b) away: S_out·(−d)", "(c) perpendicular: N⊥·d⊥"),
        strict=True,
    ):
        r = plot_scenario_field("paper-circle", term=term, n=17, ax=ax)
        r.axes.set_title(what, fontsize=10)
    save(fig, "fig1-fields")
    fig = Figure(figsize=(10.0, 4.4), layout="constrained")
    axs = fig.subplots(1, 2)
    for ax, term in zip(axs, ("total", "attract"), strict=True):
        plot_scenario_field(
            "paper-trajectory", t=20.0, term=term, n=21, style="stream", robots=False, ax=ax
        )
    save(fig, "fig1-trajectory-fields")


def errata_figures() -> None:
    """N⊥ printed vs squared with S_in/S_out; the printed vs rotated perpendicular field."""
    r = np.linspace(0.0, 20.0, 401)
    fig = Figure(figsize=(10.0, 3.6), layout="constrained")
    a0, a1 = fig.subplots(1, 2)
    a0.plot(r, n_perp(r, 0.001, 10.0, literal=True), label="printed exp(−α⊥(r − d_c))")
    a0.plot(r, n_perp(r, 0.001, 10.0), label="squared exp(−α⊥(r − d_c)²), α⊥ = 0.001")
    a0.plot(r, n_perp(r, 0.2, 10.0), "--", label="squared, α⊥ = 0.2")
    a0.set_xlabel("r (ft)")
    a0.set_title("eq. (4): N⊥ (Table I α_B = 0.001, d_c = 10)", fontsize=10)
    a0.legend(fontsize=7)
    p = FormationParams(
        widths=(3.091, 3.091), d_c=10.0, alpha_out=0.2, alpha_perp=0.001, alpha_in=1
    )
    from swarmfield.fields.formation import ring_radius

    a1.plot(r, s_out(r, 0.2), label="S_out (α_out = α_A = 0.2)")
    a1.plot(r, s_in(r, 1.0, 10.0), label="S_in (α_in = α_C = 1)")
    a1.plot(r, s_out(r, 0.001), ":", label="S_out with α_B = 0.001")
    rs = ring_radius(p)
    a1.axvline(rs, color="k", lw=0.8, ls="--", label=f"r* = {rs:.2f} ft")
    a1.axhline(0.0, color="0.6", lw=0.5)
    a1.set_xlabel("r (ft)")
    a1.set_title("eq. (3), (5): where S_in = S_out", fontsize=10)
    a1.legend(fontsize=7)
    save(fig, "errata-limiting")
    fig = Figure(figsize=(10.0, 4.6), layout="constrained")
    axs = fig.subplots(1, 2)
    for ax, form in zip(axs, ("literal", "rotated"), strict=True):
        sc = load_scenario("paper-circle", overrides=[f'formation.perp="{form}"'])
        res = plot_scenario_field(sc, term="perp", n=15, ax=ax)
        res.axes.set_title(f"eq. (6) perpendicular term, perp = {form!r}", fontsize=10)
    save(fig, "errata-perp")


def variant_figure(runs: dict[str, Path]) -> None:
    """paper-trajectory's end state with the three gradient modes (trucks and points)."""
    labels = [
        'gradient = "scaled" (shipped)',
        'gradient = "unit"',
        'gradient = "radial"',
        "point robots, radial",
        'eq. (16) literal: inner = "s_attract"',
    ]
    keys = ["as shipped", *labels[1:]]
    fig = Figure(figsize=(15.0, 5.6), layout="constrained")
    axs = fig.subplots(1, 5, sharey=True)
    for ax, key, label in zip(axs, keys, labels, strict=True):
        res = Result(runs[key])
        t_end = float(res.trajectory()["t"].max())
        p = res.plot_snapshots(ax=ax, times=[t_end])
        p.axes.set_title(label, fontsize=9)
        p.axes.legend(fontsize=6, loc="lower left")
        # the end state, near the band (the paths come in from the left, x < 85 ft)
        p.axes.set_aspect("equal", adjustable="box")
        p.axes.set_xlim(82.0, 118.0)
        p.axes.set_ylim(-27.0, 27.0)
    save(fig, "errata-gradient")


# -- runs -------------------------------------------------------------------------------------


def run_cli(name: str, out: Path) -> float:
    """``swarmfield run NAME --out OUT --force``; returns its wall time (s)."""
    exe = Path(sys.executable).with_name("swarmfield")
    cmd = [str(exe) if exe.exists() else "swarmfield", "run", name, "--out", str(out), "--force"]
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def _variant(args: tuple[str, str, list[str], str, bool]) -> tuple[str, dict]:
    label, preset, over, out, reuse = args
    if reuse and complete(Path(out)):
        return label, Result(out).metrics
    res = run(preset, out, overrides=over, force=True, plots=False)
    return label, res.metrics


def complete(run_dir: Path) -> bool:
    """True when ``run_dir`` holds a finished run with its metrics."""
    try:
        return (
            bool(json.loads((run_dir / "manifest.json").read_text())["complete"])
            and (run_dir / "metrics.json").is_file()
        )
    except (OSError, ValueError, KeyError):
        return False


KEYS = (
    ("final_band_coverage_gap_max_deg", "band gap (°)"),
    ("final_band_within_15pct_fraction", "within 15 %"),
    ("time_to_converge_s", "t_conv (s)"),
    ("converged_cross_track_max_ft", "max cross-track (ft)"),
    ("converged_shape_ratio_min", "min axis ratio"),
    ("converged_long_axis_deg_mean", "long axis (°)"),
    ("final_center_distance_mean_ft", "mean dist. (ft)"),
    ("min_separation_ft", "min sep. (ft)"),
    ("final_band_fraction", "in band"),
    ("steer_limit_time_s", "steer limit (s)"),
)


def fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, float):
        return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def table(rows: list[list[str]], head: list[str]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


HEADER = "<!-- generated by docs/make_figures.py; do not edit -->"


def section_key(heading: str) -> str:
    """What identifies a ``## heading`` of tables.md across runs: its first word (``Seeds
    1–8 (…)`` and ``Seeds 1–4 (…)`` are the same section)."""
    return heading.removeprefix("## ").split()[0] if heading.strip() != "##" else ""


def split_sections(text: str) -> list[tuple[str, str]]:
    """(heading, body) of each ``## `` section of a tables.md, in order."""
    out: list[tuple[str, list[str]]] = []
    for line in text.splitlines():
        if line.startswith("## "):
            out.append((line, []))
        elif out:
            out[-1][1].append(line)
    return [(h, "\n".join(body).strip("\n")) for h, body in out]


def merge_tables(old: str, new: list[tuple[str, str]]) -> str:
    """tables.md with the ``new`` sections replacing those of the same key in ``old``; the
    old sections this run did not make (e.g. Variants without ``--variants``) are kept, in
    their place, and new ones are appended."""
    fresh = {section_key(h): (h, b) for h, b in new}
    merged: list[tuple[str, str]] = []
    for h, b in split_sections(old):
        merged.append(fresh.pop(section_key(h), (h, b)))
    merged += [hb for hb in new if section_key(hb[0]) in fresh]
    parts = [HEADER, ""]
    for h, b in merged:
        parts += [h, "", b, ""]
    return "\n".join(parts)


def write_tables(path: Path, new: list[tuple[str, str]]) -> str:
    """Merge ``new`` into the tables file at ``path`` (see :func:`merge_tables`), write it
    atomically and return the text."""
    from swarmfield.record.atomic import atomic_write_text

    old = path.read_text(encoding="utf-8") if path.is_file() else ""
    text = merge_tables(old, new)
    atomic_write_text(path, text)
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, default=Path("runs/paper"), help="run directories")
    ap.add_argument("--variants", action="store_true", help="also run the comparisons")
    ap.add_argument("--seeds", type=int, default=0, help="also run seeds 1..N of each preset")
    ap.add_argument("--reuse", action="store_true", help="keep finished runs in --runs")
    args = ap.parse_args(argv)
    FIGURES.mkdir(parents=True, exist_ok=True)
    args.runs.mkdir(parents=True, exist_ok=True)
    runs = {name: args.runs / name for name in PRESETS}
    wall = {}
    for name in PRESETS:
        timing = args.runs / f"{name}.wall_s"  # the CLI's wall time, kept for --reuse
        if args.reuse and complete(runs[name]) and timing.is_file():
            wall[name] = float(timing.read_text())
            continue
        wall[name] = run_cli(name, runs[name])
        timing.write_text(f"{wall[name]:.3f}\n")
        print(f"ran {name} in {wall[name]:.1f} s", flush=True)
    out = ["<!-- generated by docs/make_figures.py; do not edit -->", "", "## Done when", ""]
    rows = checks(runs, wall)
    out.append(
        table(
            [[a, b, c, "pass" if d else "**FAIL**"] for a, b, c, d in rows],
            ["preset", "check", "measured", ""],
        )
    )
    out += ["", "## metrics.json (selected keys)", ""]
    mkeys = (
        "final_ring_radius_mean_ft",
        "final_band_error_rms_ft",
        "final_band_fraction",
        "final_angular_gap_cv",
        "final_band_coverage",
        "final_band_coverage_gap_max_deg",
        "final_band_within_15pct_fraction",
        "time_to_converge_s",
        "converged_cross_track_max_ft",
        "final_along_track_ft",
        "converged_shape_ratio_min",
        "final_shape_major_ft",
        "final_shape_minor_ft",
        "final_shape_long_axis_deg",
        "final_center_distance_mean_ft",
        "min_separation_ft",
        "min_obstacle_clearance_ft",
        "final_centroid_to_goal_ft",
        "final_centroid_to_center_ft",
        "speed_limit_time_s",
        "steer_limit_time_s",
        "wall_time_s",
    )
    ms = {n: Result(runs[n]).metrics for n in PRESETS}
    out.append(
        table([[k] + [fmt(ms[n].get(k)) for n in PRESETS] for k in mkeys], ["key", *PRESETS])
    )
    preset_figures(runs)
    fig1()
    errata_figures()
    if args.variants:
        vdir = args.runs / "variants"
        jobs = [
            (lab, pre, ov, str(vdir / f"v{k:02d}"), args.reuse)
            for k, (lab, pre, ov) in enumerate(VARIANTS)
        ]
        with ProcessPoolExecutor(max_workers=2) as pool:
            got = dict(pool.map(_variant, jobs))
        vruns = {lab: Path(j[3]) for lab, j in zip(got, jobs, strict=True)}
        out += ["", "## Variants of paper-trajectory (seed 1)", ""]
        out.append(
            table(
                [[lab, pre] + [fmt(got[lab].get(k)) for k, _ in KEYS] for lab, pre, _ in VARIANTS],
                ["variant", "preset", *[h for _, h in KEYS]],
            )
        )
        variant_figure(vruns)
        jobs = [
            (lab, pre, ov, str(vdir / f"c{k:02d}"), args.reuse)
            for k, (lab, pre, ov) in enumerate(CIRCLE_VARIANTS)
        ]
        with ProcessPoolExecutor(max_workers=2) as pool:
            got = dict(pool.map(_variant, jobs))
        out += ["", "## One printed form at a time, paper-circle (seed 1)", ""]
        out.append(
            table(
                [
                    [lab] + [fmt(got[lab].get(k)) for k, _ in CIRCLE_KEYS]
                    for lab, _, _ in CIRCLE_VARIANTS
                ],
                ["variant", *[h for _, h in CIRCLE_KEYS]],
            )
        )
    if args.seeds:
        sdir = args.runs / "seeds"
        jobs = [
            (f"{pre} seed {s}", pre, [f"seed={s}"], str(sdir / f"{pre}-{s}"), args.reuse)
            for pre in ("paper-trajectory", "paper-trajectory-nolimit", "paper-obstacles")
            for s in range(1, args.seeds + 1)
        ]
        with ProcessPoolExecutor(max_workers=2) as pool:
            got = dict(pool.map(_variant, jobs))
        srows = []
        for s in range(1, args.seeds + 1):
            d = {
                pre: done_when(sdir / f"{pre}-{s}")
                for pre in ("paper-trajectory", "paper-trajectory-nolimit", "paper-obstacles")
            }
            t, nl, ob = d["paper-trajectory"], d["paper-trajectory-nolimit"], d["paper-obstacles"]
            mt = Result(sdir / f"paper-trajectory-{s}").metrics
            mo = Result(sdir / f"paper-obstacles-{s}").metrics
            share = band_share(
                sdir / f"paper-trajectory-nolimit-{s}", sdir / f"paper-trajectory-{s}"
            )
            goal = np.array([100.0, 0.0])
            srows.append(
                [
                    str(s),
                    f"{mt['final_band_coverage_gap_max_deg']:.1f}",
                    fmt(mt["final_band_within_15pct_fraction"]),
                    f"{t['cross_excess_ft']:+.2f}",
                    f"{t['shape_ratio_min']:.2f}",
                    f"{t['min_separation_ft']:.2f}",
                    f"{share:.2f}",
                    f"{nl['min_separation_ft']:.2f}",
                    f"{mo['final_band_coverage_gap_max_deg']:.1f}",
                    fmt(mo["final_band_within_15pct_fraction"]),
                    f"{ob['min_clearance_ft']:.2f}",
                    f"{ob['min_separation_ft']:.2f}",
                    f"{np.hypot(*(ob['end_centroid'] - goal)):.2f}",
                ]
            )
        out += ["", f"## Seeds 1–{args.seeds} (Done-when numbers, t ≥ {SETTLED_S:g} s)", ""]
        out.append(
            table(
                srows,
                [
                    "seed",
                    "traj. gap (° ≤ 90)",
                    "traj. within 15 % (= 1)",
                    "traj. cross excess (ft, ≤ 0)",
                    "traj. min ratio (≥ 2)",
                    "traj. min sep (≥ 1)",
                    "nolimit on band (≤ 0.8)",
                    "nolimit min sep (> 0.5)",
                    "obst. gap (° ≤ 90)",
                    "obst. within 15 % (= 1)",
                    "obst. clearance (> 0)",
                    "obst. min sep (≥ 1)",
                    "obst. end to centre (≤ 5)",
                ],
            )
        )
    text = write_tables(FIGURES / "tables.md", split_sections("\n".join(out)))
    print(text)
    sizes = {p.name: p.stat().st_size for p in FIGURES.glob("*.png")}
    print(json.dumps({k: f"{v / 1024:.0f} KiB" for k, v in sorted(sizes.items())}, indent=1))
    return 0 if all(r[3] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
