"""The closed-form design rule and the scenario it writes."""

from __future__ import annotations

import math

import pytest
import typer
from typer.testing import CliRunner

import swarmfield
from swarmfield.fields import n_perp, s_in, s_out
from swarmfield.scenario.load import ScenarioError
from swarmfield.sweep.cli import register
from swarmfield.sweep.design import design, widths_of


def test_the_rule_reproduces_table_i():
    w = widths_of(alpha_in=1.0, alpha_out=0.2, alpha_perp=0.001, epsilon=0.05)
    assert w["band_out"] == pytest.approx(math.log(19) / 0.2)
    d = design(10.447798623402699, epsilon=0.05, **w)
    assert d.alpha_in == pytest.approx(1.0) and d.alpha_out == pytest.approx(0.2)
    assert d.alpha_perp == pytest.approx(0.001) and d.d_c == pytest.approx(10.0, abs=1e-9)


@pytest.mark.parametrize(("radius", "eps"), [(6.0, 0.01), (14.0, 0.05), (30.0, 0.2)])
def test_each_function_is_within_eps_at_its_width_and_the_ring_is_at_the_radius(radius, eps):
    d = design(radius, band_in=3.0, band_out=2.5 * radius, band_perp=4.0, epsilon=eps)
    assert float(s_in(d.d_c + 3.0, d.alpha_in, d.d_c)) == pytest.approx(0.5 - eps)
    assert float(s_out(2.5 * radius, d.alpha_out)) == pytest.approx(eps)
    assert float(n_perp(d.d_c + 4.0, d.alpha_perp, d.d_c)) == pytest.approx(eps)
    assert float(s_in(radius, d.alpha_in, d.d_c)) == pytest.approx(
        float(s_out(radius, d.alpha_out)), abs=1e-12
    )


def test_a_design_without_a_ring_is_refused():
    with pytest.raises(ScenarioError, match="d_c would be"):
        design(2.0, band_in=30.0, band_out=100.0, band_perp=4.0)
    with pytest.raises(ScenarioError, match="epsilon = 0.7"):
        design(10.0, band_in=3.0, band_out=15.0, band_perp=4.0, epsilon=0.7)


def app():
    a = typer.Typer()
    register(a)
    a.callback()(lambda: None)
    return a


def test_design_command_writes_a_scenario_that_forms_its_ring(tmp_path):
    spec = tmp_path / "design.toml"
    spec.write_text(
        'base = "paper-circle"\nradius = 14.0\nband_in = 2.0\nband_out = 30.0\n'
        "band_perp = 6.0\n[set]\nduration = 30.0\n"
    )
    out = tmp_path / "designed.toml"
    res = CliRunner().invoke(app(), ["design", str(spec), "--out", str(out), "--epsilon", "0.05"])
    assert res.exit_code == 0, res.output
    assert "design: wrote" in res.output and "ring r* = 14 ft" in res.output
    sc = swarmfield.load_scenario(out)
    assert sc.formation.alpha_in == pytest.approx(math.log(19) / 2.0)
    m = swarmfield.simulate(out, tmp_path / "run", plots=False).metrics
    assert m["ring_radius_target_ft"] == pytest.approx(14.0)
    assert m["final_ring_radius_mean_ft"] == pytest.approx(14.0, abs=0.7)
    assert m["final_band_fraction"] == 1.0


def test_design_command_errors_are_scenario_errors(tmp_path):
    res = CliRunner().invoke(
        app(), ["design", "--out", str(tmp_path / "d.toml"), "--radius", "10", "--band-in", "2"]
    )
    assert isinstance(res.exception, ScenarioError)
    assert "band_out: required key is missing" in str(res.exception)
    res = CliRunner().invoke(
        app(),
        [
            "design",
            "--out",
            str(tmp_path / "d.txt"),
            "--radius",
            "10",
            "--band-in",
            "2",
            "--band-out",
            "15",
            "--band-perp",
            "4",
        ],
    )
    assert "must name a .toml file" in str(res.exception)
