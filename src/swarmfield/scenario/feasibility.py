"""Feasibility: can each band hold its robots at the avoidance distance?

A scenario that is valid but cannot do what it asks is loaded with a
:class:`swarmfield.FeasibilityWarning` (not an error: it may be what the user studies):
:func:`feasibility_problems` says why, once per time it happens (at the start and after each
event).
"""

from __future__ import annotations

import numpy as np

from swarmfield.scenario.errors import ScenarioError
from swarmfield.scenario.schema import Scenario
from swarmfield.scenario.timeline import timeline

__all__ = ["FeasibilityWarning", "feasibility_problems"]


class FeasibilityWarning(UserWarning):
    """A scenario that runs but cannot do what it asks, e.g. more robots than the band holds
    at the avoidance distance (n × D > band perimeter). Warned once, when it is loaded."""


def feasibility_problems(sc: Scenario) -> list[str]:
    """Why a band cannot hold its robots at the avoidance distance, once per time it happens:
    at the start and after each event. A group's robots share a band with every group of
    the same formation; with n robots on it at a fixed ``avoidance.distance`` D (ft), a ring
    of perimeter P (ft; :func:`swarmfield.fields.formation.band_perimeter`) needs n × D ≤ P,
    a shell of area A (ft²) needs n ≤ A / (√3/2 · D²) (the triangular lattice). D = "auto"
    is feasible by construction; no band (limiting functions off) or no robot avoidance has
    nothing to check.
    """
    # Imported here: loading a scenario (and so the CLI) need not load numba and scipy.
    from swarmfield.fields.formation import band_area, band_perimeter, ring_radius
    from swarmfield.scenario.build import formation_params

    seen: set[tuple] = set()
    names = sc.swarm.group_names

    def check(params: Scenario, counts: list[int], when: str) -> list[str]:
        out = []
        forms = [params.group_formation(k) for k in range(len(names))]
        for k in range(len(names)):
            a = params.group_avoidance(k)
            if not a.enabled or a.distance == "auto" or a.distance is None:
                continue
            n = sum(c for c, f in zip(counts, forms, strict=True) if f == forms[k])
            if n < 2 or counts[k] == 0:
                continue
            form = formation_params(params, forms[k])
            r = ring_radius(form)
            if r <= 0:
                continue
            d = float(a.distance)
            who = "" if sc.swarm.groups is None else f"group {names[k]!r}: "
            if form.shape == "shell" and form.dim == 3:
                area = band_area(form)
                most = int(area / (np.sqrt(3.0) / 2.0 * d * d))
                if n <= most or (n, d, area) in seen:
                    continue
                seen.add((n, d, area))
                out.append(
                    f"{when}{who}{n} robots at avoidance.distance = {d:g} ft need "
                    f"{n * np.sqrt(3.0) / 2.0 * d * d:.4g} ft² of shell, but the shell "
                    f"(r* = {r:.4g} ft) is {area:.4g} ft²: at most {most} can keep {d:g} ft "
                    "apart on it; lower the count or avoidance.distance, raise formation.d_c, "
                    'or use avoidance.distance = "auto"'
                )
                continue
            perimeter = band_perimeter(form)
            if n * d <= perimeter or (n, d, perimeter) in seen:
                continue
            seen.add((n, d, perimeter))
            out.append(
                f"{when}{who}{n} robots at avoidance.distance = {d:g} ft need {n * d:.4g} ft of "
                f"band, but the band (r* = {r:.4g} ft) is {perimeter:.4g} ft around: they "
                f"cannot keep {d:g} ft apart on it (at most {int(perimeter // d)} can); lower "
                "swarm.count or avoidance.distance, raise formation.d_c, or use "
                'avoidance.distance = "auto"'
            )
        return out

    if sc.swarm.groups is None:
        counts = [sc.swarm.n]
        group_of = [0] * sc.swarm.n
    else:
        counts = [g.n for g in sc.swarm.groups]
        group_of = [k for k, g in enumerate(sc.swarm.groups) for _ in range(g.n)]
    problems = check(sc, counts, "")
    try:
        tl = timeline(sc)
    except ScenarioError:  # an event that cannot be applied is reported when it is
        return problems
    for k, (t, e, params) in enumerate(tl):
        for i in e.remove or ():
            if i < len(group_of) and counts[group_of[i]] > 0:
                counts[group_of[i]] -= 1
        for name in e.remove_group or ():
            if name in names:
                counts[names.index(name)] = 0
        if e.add is not None:
            g = names.index(e.add.group) if e.add.group in names else 0
            counts[g] += e.add.n
            group_of += [g] * e.add.n
        problems += check(params, counts, f"after event {k} (t = {t:g} s): ")
    return problems
