"""The closed-form design rule: limiting-function steepness from band widths and a tolerance.

A sigmoid σ(α·x) is within ε of its limits once |x| ≥ ΔR when α = ln((1 − ε)/ε) / ΔR; the
Gaussian band exp(−α⊥ x²) has fallen to ε at |x| = ΔR⊥ when α⊥ = −ln ε / ΔR⊥². Applied to
eq. (3)–(5):

- S_in = σ(α_in (r − d_c)) − ½ rises from 0 at d_c to within ε of ½ at d_c + ΔR_in;
- S_out = 1 − σ(α_out r) falls from ½ at the centre to ε at ΔR_out;
- N⊥ = exp(−α⊥ (r − d_c)²) falls from 1 at d_c to ε at d_c ± ΔR⊥.

The ring forms where S_in = S_out (r*, :func:`swarmfield.fields.ring_radius`), a little
outside d_c; for a ring radius r* asked for, d_c follows in closed form too:
σ(α_in (r* − d_c)) = 3/2 − σ(α_out r*), so d_c = r* − logit(3/2 − σ(α_out r*)) / α_in.

Table I's values (α_out = 0.2, α⊥ = 0.001, α_in = 1, d_c = 10) are, with ε = 0.05, ΔR_out ≈
14.7 ft, ΔR⊥ ≈ 54.7 ft and ΔR_in ≈ 2.94 ft for a ring at r* ≈ 10.45 ft
(:func:`widths_of`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomli_w
from scipy.special import expit, logit

from swarmfield.record.atomic import atomic_write_text
from swarmfield.scenario.load import ScenarioError, load_scenario
from swarmfield.scenario.schema import Scenario
from swarmfield.sweep.spec import DesignSpec, assign, base_data


@dataclass(frozen=True, slots=True)
class Design:
    """The designed formation keys (``[formation]`` of a scenario) and the ring they make."""

    d_c: float
    alpha_in: float
    alpha_out: float
    alpha_perp: float
    ring_radius: float

    def updates(self) -> dict[str, float]:
        """The scenario keys this design sets."""
        return {
            "formation.d_c": self.d_c,
            "formation.alpha_in": self.alpha_in,
            "formation.alpha_out": self.alpha_out,
            "formation.alpha_perp": self.alpha_perp,
        }


def sigmoid_alpha(width: float, epsilon: float) -> float:
    """α = ln((1 − ε)/ε) / ΔR (1/ft): σ(α·x) is within ε of 0 or 1 for |x| ≥ ΔR ft."""
    return math.log((1.0 - epsilon) / epsilon) / width


def gaussian_alpha(width: float, epsilon: float) -> float:
    """α⊥ = −ln ε / ΔR² (1/ft²): exp(−α⊥ x²) = ε at |x| = ΔR ft."""
    return -math.log(epsilon) / (width * width)


def design(
    radius: float, *, band_in: float, band_out: float, band_perp: float, epsilon: float = 0.05
) -> Design:
    """The α's and d_c of a ring at ``radius`` ft (r*, where S_in = S_out).

    Parameters
    ----------
    radius : ring radius r* (ft).
    band_in, band_out, band_perp : ΔR_in, ΔR_out, ΔR⊥ (ft), see the module docstring.
    epsilon : the tolerance ε, 0 < ε < ½.

    Raises
    ------
    ScenarioError
        A combination without a ring at ``radius`` (d_c would be ≤ 0).
    """
    for name, v in (
        ("radius", radius),
        ("band_in", band_in),
        ("band_out", band_out),
        ("band_perp", band_perp),
    ):
        if not (v > 0 and math.isfinite(v)):
            raise ScenarioError(f"{name} = {v!r}: must be a finite length > 0 ft")
    if not 0 < epsilon < 0.5:
        raise ScenarioError(f"epsilon = {epsilon!r}: must be > 0 and < 0.5")
    a_in = sigmoid_alpha(band_in, epsilon)
    a_out = sigmoid_alpha(band_out, epsilon)
    a_perp = gaussian_alpha(band_perp, epsilon)
    target = 1.5 - float(expit(a_out * radius))  # σ(α_in (r* − d_c)) at the ring, in (½, 1)
    d_c = radius - float(logit(target)) / a_in
    if not d_c > 0:
        raise ScenarioError(
            f"radius = {radius:g} ft with band_in = {band_in:g} ft and band_out = {band_out:g} "
            f"ft: d_c would be {d_c:.3g} ft (must be > 0); widen band_out or narrow band_in"
        )
    return Design(d_c, a_in, a_out, a_perp, radius)


def widths_of(
    alpha_in: float, alpha_out: float, alpha_perp: float, epsilon: float = 0.05
) -> dict[str, float]:
    """The band widths ΔR_in, ΔR_out, ΔR⊥ (ft) that give these α's (the rule inverted)."""
    k = math.log((1.0 - epsilon) / epsilon)
    return {
        "band_in": k / alpha_in,
        "band_out": k / alpha_out,
        "band_perp": math.sqrt(-math.log(epsilon) / alpha_perp),
    }


def designed_scenario(spec: DesignSpec, spec_dir: str | Path = ".") -> tuple[Scenario, Design]:
    """The base scenario (with ``[set]``) with the design applied, validated."""
    with warnings.catch_warnings():  # the base before the design is not what is written
        warnings.simplefilter("ignore")
        data = base_data(spec, spec_dir)
    d = design(
        spec.radius,
        band_in=spec.band_in,
        band_out=spec.band_out,
        band_perp=spec.band_perp,
        epsilon=spec.epsilon,
    )
    data = assign(data, d.updates())
    if spec.name is not None:
        data["name"] = spec.name
    sc = load_scenario(data)
    f = sc.formation
    if not f.limiting or f.inner != "s_in":
        raise ScenarioError(
            "formation: the design needs the limiting functions S_in and S_out "
            '(formation.limiting = true, formation.inner = "s_in")'
        )
    from swarmfield.fields import ring_radius
    from swarmfield.scenario.build import build_formation

    got = ring_radius(build_formation(sc))
    if abs(got - spec.radius) > 1e-6 * max(1.0, spec.radius):  # the closed form, checked
        raise ScenarioError(f"design: the ring came out at {got:.6g} ft, not {spec.radius:g}")
    return sc, d


def write_design(spec: DesignSpec, out: str | Path, spec_dir: str | Path = ".") -> Design:
    """Write the designed scenario to ``out`` (TOML, atomically) and return the design."""
    out = Path(out)
    if out.suffix.lower() != ".toml":
        raise ScenarioError(f"--out {out}: must name a .toml file")
    if not out.parent.is_dir():
        raise ScenarioError(f"--out {out}: directory {out.parent} does not exist")
    sc, d = designed_scenario(spec, spec_dir)
    data: dict[str, Any] = sc.to_dict()
    note = (
        f"designed: ring r* = {d.ring_radius:g} ft, eps = {spec.epsilon:g}, band widths "
        f"in/out/perp = {spec.band_in:g}/{spec.band_out:g}/{spec.band_perp:g} ft"
    )
    data["description"] = f"{data.get('description', '')} [{note}]".strip()
    load_scenario(data)  # what is written loads
    atomic_write_text(out, tomli_w.dumps(data))
    return d
