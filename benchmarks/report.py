"""Markdown tables of benchmarks/results/benchmarks.json (for docs/performance.md).

.venv/bin/python benchmarks/report.py [path/to/benchmarks.json]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

DEFAULT = Path(__file__).resolve().parent / "results" / "benchmarks.json"
NAMES = {
    "fused": "fused (numba)",
    "numpy": "numpy reference engine",
    "ckdtree": "cKDTree + numpy",
    "python": "per-robot Python loop",
}


def _rate(x: float) -> str:
    return f"{x / 1e6:.2f} M" if x >= 1e5 else f"{x / 1e3:.1f} k"


def scaling_table(report: dict) -> str:
    lines = [
        "| implementation | vehicle | N | steps | robot-steps/s | ns / robot-step (wall) "
        "| CPU ns / robot-step | peak RSS (MiB) |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    rows = [c for c in report["cases"] if c["spec"]["case"] == "scaling" and "result" in c]
    order = list(NAMES)
    rows.sort(key=lambda c: (order.index(c["spec"]["impl"]), c["spec"]["vehicle"], c["spec"]["n"]))
    for c in rows:
        s, r = c["spec"], c["result"]
        name = NAMES[s["impl"]] + (f", neighbour_skin = {s['skin']}" if "skin" in s else "")
        lines.append(
            f"| {name} | {s['vehicle']} | {s['n']:,} | {s['steps']} "
            f"| {_rate(r['robot_steps_per_s'])} | {r['ns_per_robot_step']:,.0f} "
            f"| {r['cpu_ns_per_robot_step']:,.0f} | {r['peak_rss_mib']:.0f} |"
        )
    for c in report["cases"]:
        if c["spec"]["case"] == "irsim" and c.get("result", {}).get("status") == "ok":
            r = c["result"]
            lines.append(
                f"| IR-SIM {r['version']} (omni, own step) | — | {r['robots']:,} | {r['steps']} "
                f"| {_rate(r['robot_steps_per_s'])} | {1e9 / r['robot_steps_per_s']:,.0f} "
                f"| — | {r['peak_rss_mib']:.0f} |"
            )
        elif c["spec"]["case"] == "irsim":
            lines.append(f"| IR-SIM | — | {c['spec']['n']} | — | {c.get('result')} | | | |")
    return "\n".join(lines)


def targets_table(report: dict) -> str:
    lines = ["| target | wanted | reached | met |", "| --- | --- | ---: | --- |"]
    for name, t in report["targets"].items():
        reached = t["reached"]
        shown = f"{reached:,.3g}" if isinstance(reached, float) else str(reached)
        span = f" ({t['span']})" if "span" in t else ""
        lines.append(f"| {name}{span} | {t['target']} | {shown} | {'yes' if t['met'] else 'no'} |")
    return "\n".join(lines)


def main() -> None:
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT
    report = json.loads(path.read_text())
    before, after = report["load_average_before"], report["load_average_after"]
    print(f"mode {report['mode']}, load average {before} -> {after}, ", end="")
    print(f"total {report['total_wall_s']:.0f} s\n")
    print(targets_table(report), "\n")
    print(scaling_table(report), "\n")
    for c in report["cases"]:
        if c["spec"]["case"] in (
            "paper_circle",
            "big_scenario",
            "first_call",
            "figure_presets",
            "step_parts",
            "transcendentals",
            "vectorisation",
            "neighbour_list",
            "skins",
        ):
            print(json.dumps(c["spec"]), json.dumps(c.get("result"), default=float), "\n")
    print(json.dumps(report["cli"], indent=1), "\n")
    print(json.dumps(report["ratios"], indent=1))


if __name__ == "__main__":
    main()
