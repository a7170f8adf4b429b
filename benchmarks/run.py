"""Run every benchmark and write benchmarks/results/benchmarks.json and a plot of the cost per
robot-step against N (benchmarks/results/cost_per_robot_step.png).

    .venv/bin/python benchmarks/run.py            # everything, ~7 min on 2 cores
    .venv/bin/python benchmarks/run.py --quick    # a subset with fewer steps, < 1 min

Each case runs in a fresh process (:mod:`cases`), so that its peak resident memory (VmHWM) is
its own; the CLI cases time ``swarmfield run`` as a subprocess. The JSON records the machine,
the load average before and after (the CPUs may be shared: compare ``cpu_s`` with ``wall_s``),
every case, and the speed and memory targets with what was reached.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
PYTHON = sys.executable
CLI = str(Path(PYTHON).with_name("swarmfield"))

FULL_N = [10, 1_000, 10_000, 100_000, 1_000_000]
#: Steps in one call at least, for the fused step: a call's own cost (the robots gathered and
#: sorted once, the state copied back; ≈ 1–2 steps' worth at 10⁶) is then a small share at
#: every N, so the rates compare steps, not calls.
FUSED_MIN_STEPS = 20
QUICK_N = [10, 1_000, 10_000]


def steps_for(n: int, budget: float, lo: int = 3, hi: int = 20_000) -> int:
    """Steps giving about ``budget`` robot-steps (at least ``lo``, at most ``hi``)."""
    return int(max(lo, min(hi, budget // n)))


def _scaling(impl: str, vehicle: str, n: int, steps: int, repeats: int = 1) -> dict:
    spec = {"case": "scaling", "impl": impl, "vehicle": vehicle, "n": n, "steps": steps}
    return {**spec, "repeats": repeats}


def plan(quick: bool) -> list[dict]:
    """The list of case specs (see cases.py)."""
    cases: list[dict] = [{"case": "first_call", "cache": "warm"}]
    if not quick:
        cases.insert(0, {"case": "first_call", "cache": "cold"})
    cases.append({"case": "paper_circle", "numpy_steps": 500 if quick else 6000})
    sizes = QUICK_N if quick else FULL_N
    fused_budget = 1e6 if quick else 4e6
    for vehicle in ("point", "rc_truck"):
        for n in sizes:
            steps = steps_for(n, fused_budget, lo=FUSED_MIN_STEPS)
            # best of two at every size, 10⁶ included: the 10⁶/10⁵ target compares rates, and
            # one run's noise on this machine is larger than the 10 % it allows
            cases.append(_scaling("fused", vehicle, n, steps, repeats=2))
        for n in [s for s in sizes if s <= (1_000 if quick else 100_000)]:
            steps = steps_for(n, 1e5 if quick else 5e5, hi=1_000 if quick else 2_000)
            cases.append(_scaling("numpy", vehicle, n, steps))
        for n in [10, 100] if quick else [10, 100, 1_000]:
            cases.append(_scaling("python", vehicle, n, {10: 200, 100: 10, 1_000: 2}[n]))
        for n in [10_000] if quick else [1_000, 10_000, 100_000]:
            steps = {1_000: 50, 10_000: 10, 100_000: 3}[n]
            cases.append(_scaling("ckdtree", vehicle, n, steps))
    for n in [10_000] if quick else [100_000, 1_000_000]:  # the cell list every step, beside
        steps = steps_for(n, fused_budget, lo=FUSED_MIN_STEPS)  # the neighbour list (default)
        cases.append({**_scaling("fused", "rc_truck", n, steps, repeats=2), "skin": 0})
    for vehicle in ("mixed", "uav"):  # three groups in one step; 3D
        for n in [1_000, 10_000] if quick else [1_000, 10_000, 100_000, 1_000_000]:
            steps = steps_for(n, fused_budget, lo=FUSED_MIN_STEPS)
            cases.append(_scaling("fused", vehicle, n, steps, repeats=2))
    cases.append(
        {
            "case": "figure_presets",
            "steps": 500 if quick else 2000,
            "numpy_steps": 50 if quick else 200,
        }
    )
    cases.append({"case": "step_parts", "n": 10_000 if quick else 100_000})
    cases.append({"case": "transcendentals", "n": 200_000 if quick else 1_000_000})
    cases.append({"case": "pair_term", "reps": 2_000 if quick else 20_000})
    cases.append({"case": "neighbour_list", "n": 10_000 if quick else 100_000})
    cases.append({"case": "skins", "n": 5_000, "warm_steps": 50 if quick else 200})
    if not quick:
        cases.append({"case": "vectorisation", "cache": "cold"})
    for n in [100] if quick else [10, 100, 1_000]:
        cases.append({"case": "irsim", "n": n, "steps": {10: 200, 100: 30, 1_000: 3}[n]})
    if not quick:
        cases.append({"case": "big_scenario", "n": 100_000, "ckdtree_steps": 3})
    return cases


def run_case(spec: dict) -> dict:
    """Run one case in a fresh process; its JSON result (or the error)."""
    env = dict(os.environ, BENCH_T0=repr(time.time()))
    tmp = None
    if spec.get("cache") == "cold":
        tmp = tempfile.TemporaryDirectory(prefix="numba-cold-")
        env["NUMBA_CACHE_DIR"] = tmp.name
    t = time.perf_counter()
    proc = subprocess.run(
        [PYTHON, str(HERE / "cases.py"), json.dumps(spec)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
    )
    wall = time.perf_counter() - t
    if tmp is not None:
        tmp.cleanup()
    if proc.returncode != 0:
        return {"spec": spec, "error": proc.stderr.strip().splitlines()[-1:], "process_s": wall}
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["process_s"] = wall
    return out


def time_command(
    args: list[str], repeats: int, timeout: float = 600.0, env: dict | None = None
) -> dict:
    """Least wall time (s) of a command run as a subprocess ``repeats`` times."""
    best = math.inf
    shown = " ".join(Path(a).name if a.startswith("/") else a for a in args)
    for _ in range(repeats):
        t = time.perf_counter()
        try:
            proc = subprocess.run(
                args, capture_output=True, text=True, cwd=ROOT, timeout=timeout, env=env
            )
        except subprocess.TimeoutExpired:
            return {"command": shown, "error": f"timed out after {timeout:g} s"}
        best = min(best, time.perf_counter() - t)
        if proc.returncode != 0:
            return {"command": shown, "error": proc.stderr.strip().splitlines()[-1:]}
    return {"command": shown, "wall_s": best, "repeats": repeats}


def cli_cases(quick: bool) -> dict:
    """``swarmfield run`` end to end: paper-circle into an empty numba cache (a fresh machine's
    first run: everything compiles), then warm with and without plots, the import alone, and
    (full mode) the 10⁵-robot rc_truck scenario."""
    out: dict = {}
    with tempfile.TemporaryDirectory(prefix="bench-cli-") as tmp:
        run_dir = str(Path(tmp) / "paper-circle")
        warm = [CLI, "run", "paper-circle", "--out", run_dir, "--force"]
        cold_env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba-cache"))
        out["paper_circle_cold_cache"] = time_command(warm, 1, env=cold_env)
        time_command(warm, 1)  # warms the default numba cache and the file cache
        out["paper_circle_plots"] = time_command(warm, 1 if quick else 2)
        if not quick:
            out["paper_circle_no_plots"] = time_command([*warm, "--no-plots"], 1)
        out["import_cli"] = time_command([PYTHON, "-c", "import swarmfield.cli"], 2)
        if not quick:
            import tomli_w

            sys.path.insert(0, str(HERE))
            from cases import swarm_scenario

            n = 100_000
            sc = swarm_scenario(n, "rc_truck", radius=math.sqrt(n * 10.0 / math.pi))
            sc["name"] = "bench-100k-rc_truck"
            path = Path(tmp) / "big.toml"
            path.write_text(tomli_w.dumps(sc))
            big = [CLI, "run", str(path), "--out", str(Path(tmp) / "big"), "--force"]
            out["big_100k_rc_truck_no_plots"] = time_command([*big, "--no-plots"], 1, 150.0)
            out["big_100k_rc_truck_plots"] = time_command(big, 1, 90.0)
    return out


def machine() -> dict:
    """The machine the numbers come from."""
    cpu = "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numba
    import numpy
    import scipy

    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT
        ).stdout.strip()
    except OSError:
        commit = "?"
    return {
        "nproc": os.cpu_count(),
        "cpu_model": cpu,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "numba": numba.__version__,
        "scipy": scipy.__version__,
        "numba_threads": numba.config.NUMBA_NUM_THREADS,
        "git_commit": commit,
    }


def _pick(results: list[dict], **match) -> list[dict]:
    return [r for r in results if all(r["spec"].get(k) == v for k, v in match.items())]


def _target(target: str, reached: float, met: bool) -> dict:
    return {"target": target, "reached": reached, "met": bool(met)}


def _rate_of(results: list[dict], vehicle: str, n: int) -> float | None:
    rows = [
        r for r in _pick(results, case="scaling", impl="fused", vehicle=vehicle, n=n, skin=None)
    ]
    return rows[0]["result"]["robot_steps_per_s"] if rows and "result" in rows[0] else None


def targets(results: list[dict], cli: dict) -> dict:
    """The speed and memory targets (issues 5, 9 and 14) against what this run reached."""
    out: dict = {}
    pc = _pick(results, case="paper_circle")
    if pc and "result" in pc[0]:
        rtf = pc[0]["result"]["fused_chunks"]["realtime_factor"]
        out["paper_circle_realtime_factor"] = _target(">= 1500", rtf, rtf >= 1500)
    wall = cli.get("paper_circle_plots", {}).get("wall_s")
    if wall is not None:
        out["cli_warm_end_to_end_s"] = _target("<= 3 s with plots", wall, wall <= 3)
    wall = cli.get("paper_circle_cold_cache", {}).get("wall_s")
    if wall is not None:
        out["cli_first_run_s"] = _target("<= 15 s (numba compiling)", wall, wall <= 15)
    truck = _rate_of(results, "rc_truck", 100_000)
    if truck is not None:
        out["rc_truck_1e5_robot_steps_per_s"] = _target(">= 3e6", truck, truck >= 3e6)
    mixed = _rate_of(results, "mixed", 100_000)
    if mixed is not None and truck is not None:
        ratio = mixed / truck
        out["mixed_1e5_over_rc_truck"] = _target(">= 0.8", ratio, ratio >= 0.8)
    uav = _rate_of(results, "uav", 100_000)
    if uav is not None:
        out["uav_3d_1e5_robot_steps_per_s"] = _target(">= 2.5e6", uav, uav >= 2.5e6)
    big = [
        r
        for r in _pick(results, case="scaling", impl="fused", n=1_000_000, skin=None)
        if "result" in r
    ]
    if big:
        peak = max(r["result"]["peak_rss_mib"] for r in big)
        out["n_1e6_peak_rss_mib"] = _target("<= 1024 MiB (no recorder)", peak, peak <= 1024)
    for vehicle in ("point", "rc_truck", "mixed", "uav"):
        rows = [
            r
            for r in _pick(results, case="scaling", impl="fused", vehicle=vehicle, skin=None)
            if "result" in r and 1_000 <= r["spec"]["n"] <= 1_000_000
        ]
        if len(rows) >= 2:
            costs = [r["result"]["ns_per_robot_step"] for r in rows]
            ratio = max(costs) / min(costs)
            sizes = [r["spec"]["n"] for r in rows]
            entry = _target("max/min <= 2 over N = 1e3 … 1e6", ratio, ratio <= 2)
            entry["span"] = f"N = {min(sizes)} … {max(sizes)}"
            out[f"flat_cost_{vehicle}"] = entry
    # the SIMD step's goals (not met yet: docs/performance.md says what bounds the step)
    if truck is not None:
        out["rc_truck_1e5_simd_goal"] = _target(">= 1e7", truck, truck >= 1e7)
    if pc and "result" in pc[0]:
        rtf = pc[0]["result"]["fused_chunks"]["realtime_factor"]
        out["paper_circle_realtime_factor_simd_goal"] = _target(">= 3000", rtf, rtf >= 3000)
    big_truck = _rate_of(results, "rc_truck", 1_000_000)
    if big_truck is not None and truck is not None:
        ratio = big_truck / truck  # "the same rate", within the ±10 % the serial cases vary by
        out["rc_truck_1e6_over_1e5_simd_goal"] = _target(">= 0.9", ratio, ratio >= 0.9)
    cells = [r for r in _pick(results, case="scaling", impl="fused", n=100_000, skin=0)]
    if cells and "result" in cells[0] and truck is not None:
        ratio = truck / cells[0]["result"]["robot_steps_per_s"]
        out["rc_truck_1e5_list_over_cells"] = _target(">= 1", ratio, ratio >= 1)
    figs = _pick(results, case="figure_presets")
    if figs and "result" in figs[0]:
        for name, r in figs[0]["result"].items():
            if isinstance(r, dict):
                out[f"{name}_fused_over_numpy"] = _target(">= 20", r["speedup"], r["speedup"] >= 20)
    return out


def ratios(results: list[dict]) -> dict:
    """Fused robot-steps/s over each peer's, at the same N and vehicle."""
    out: dict = {}
    fused = {
        (r["spec"]["vehicle"], r["spec"]["n"]): r["result"]["robot_steps_per_s"]
        for r in _pick(results, case="scaling", impl="fused", skin=None)
        if "result" in r
    }
    for r in results:
        s = r["spec"]
        if s["case"] == "scaling" and s["impl"] != "fused" and "result" in r:
            key = (s["vehicle"], s["n"])
            if key in fused:
                rate = r["result"]["robot_steps_per_s"]
                out[f"fused/{s['impl']} {s['vehicle']} N={s['n']}"] = fused[key] / rate
        if s["case"] == "irsim" and r.get("result", {}).get("status") == "ok":
            for vehicle in ("point", "rc_truck"):
                key = (vehicle, s["n"])
                if key in fused:
                    rate = r["result"]["robot_steps_per_s"]
                    out[f"fused/irsim {vehicle} N={s['n']}"] = fused[key] / rate
    return out


def plot(results: list[dict], path: Path) -> None:
    """Cost per robot-step (ns, wall) against N, log–log, one line per implementation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    styles = {"fused": "o-", "numpy": "s--", "ckdtree": "^-.", "python": "x:"}
    labels = {
        "fused": "swarmfield fused (numba)",
        "numpy": "swarmfield numpy reference",
        "ckdtree": "cKDTree + numpy",
        "python": "per-robot Python loop",
    }
    for impl, style in styles.items():
        for vehicle in ("point", "rc_truck", "mixed", "uav"):
            picked = _pick(results, case="scaling", impl=impl, vehicle=vehicle, skin=None)
            rows = sorted(
                (r["spec"]["n"], r["result"]["ns_per_robot_step"]) for r in picked if "result" in r
            )
            if rows:
                n, c = zip(*rows, strict=True)
                ax.plot(n, c, style, label=f"{labels[impl]}, {vehicle}")
    irs = sorted(
        (r["result"]["robots"], 1e9 / r["result"]["robot_steps_per_s"])
        for r in _pick(results, case="irsim")
        if r.get("result", {}).get("status") == "ok"
    )
    if irs:
        n, c = zip(*irs, strict=True)
        ax.plot(n, c, "d-", color="grey", label="IR-SIM (omni robots, its own step)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("robots N")
    ax.set_ylabel("wall time per robot-step (ns)")
    ax.set_title(
        "Cost per robot-step, avoidance on, ~20 neighbours in the cut-off\n"
        "(mixed: rc_truck + unicycle + point in one step; uav: 3D shell)",
        fontsize=10,
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="a subset with fewer steps (< 1 min)")
    p.add_argument("--out", type=Path, default=RESULTS, help="results directory")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    load_before = os.getloadavg()
    results = []
    for spec in plan(args.quick):
        if spec.get("cache") == "warm":
            run_case(spec)  # fills the default numba cache if a source change emptied it
        r = run_case(spec)
        results.append(r)
        brief = {k: v for k, v in r.get("result", {}).items() if not isinstance(v, dict)}
        shown = r.get("error") or json.dumps(brief, default=float)[:160]
        print(json.dumps(spec), "->", shown, flush=True)
    cli = cli_cases(args.quick)
    print("cli:", json.dumps(cli), flush=True)
    report = {
        "mode": "quick" if args.quick else "full",
        "machine": machine(),
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
        "total_wall_s": time.perf_counter() - started,
        "targets": targets(results, cli),
        "ratios": ratios(results),
        "cli": cli,
        "cases": results,
    }
    (args.out / "benchmarks.json").write_text(json.dumps(report, indent=1, default=float))
    plot(results, args.out / "cost_per_robot_step.png")
    print(json.dumps(report["targets"], indent=1, default=float))
    print(f"wrote {args.out / 'benchmarks.json'} and {args.out / 'cost_per_robot_step.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
