"""Sobol' indices with SALib: the sample, the analysis, missing values, a small study."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from swarmfield.scenario.load import ScenarioError
from swarmfield.sweep.cluster import connect
from swarmfield.sweep.sensitivity import analyze, outputs, run_sensitivity, sample_points
from swarmfield.sweep.spec import SensitivitySpec, read_spec, validate_spec


def spec(**extra):
    data = {
        "params": [
            {"key": "formation.alpha_in", "low": 0.5, "high": 2.0},
            {"key": "formation.alpha_perp", "low": 1e-4, "high": 1e-2, "log": True},
        ],
        "metrics": ["time_to_converge_s"],
        "samples": 64,
        **extra,
    }
    return validate_spec(data, SensitivitySpec)


def test_sample_is_saltelli_in_bounds_and_log_space():
    s = spec()
    pts = sample_points(s)
    assert len(pts) == 64 * (2 + 2)
    a = np.array([p["formation.alpha_in"] for p in pts])
    b = np.array([p["formation.alpha_perp"] for p in pts])
    assert a.min() >= 0.5 and a.max() <= 2.0 and b.min() >= 1e-4 and b.max() <= 1e-2
    assert np.median(b) < 2e-3  # uniform in log: the median is near the geometric mean
    assert len(sample_points(spec(second_order=True))) == 64 * (2 * 2 + 2)


def test_analysis_of_a_known_function_finds_its_indices():
    s = spec(samples=256)
    pts = sample_points(s)
    x1 = np.array([p["formation.alpha_in"] for p in pts])
    results = pd.DataFrame({"point": range(len(pts)), "status": "ok", "time_to_converge_s": x1})
    first, _ = analyze(s, outputs(results, s, len(pts)))
    pd.testing.assert_frame_equal(first, analyze(s, outputs(results, s, len(pts)))[0])
    t = first.set_index("param")
    assert t.loc["formation.alpha_in", "S1"] == pytest.approx(1.0, abs=0.05)
    assert abs(t.loc["formation.alpha_perp", "ST"]) < 0.05
    assert (first["S1_conf"] >= 0).all() and list(first.columns) == [
        "metric",
        "param",
        "S1",
        "S1_conf",
        "ST",
        "ST_conf",
    ]


def test_missing_values_need_a_stand_in():
    s = spec(samples=2)
    n = len(sample_points(s))
    results = pd.DataFrame(
        {"point": range(n), "status": "ok", "time_to_converge_s": [None] + [5.0] * (n - 1)}
    )
    with pytest.raises(ScenarioError, match="give missing.time_to_converge_s = VALUE"):
        outputs(results, s, n)
    filled = outputs(results, spec(samples=2, missing={"time_to_converge_s": 40.0}), n)
    assert filled["time_to_converge_s"][0] == 40.0
    with pytest.raises(ScenarioError, match="not a column of the runs"):
        outputs(results, spec(samples=2, metrics=["nope"]), n)


def test_samples_must_be_a_power_of_two(tmp_path):
    with pytest.raises(ScenarioError, match="samples = 48: must be a power of 2"):
        spec(samples=48)
    p = tmp_path / "s.toml"
    p.write_text('metrics = ["a"]\n[[params]]\nkey = "formation.alpha"\nlow = 1.0\nhigh = 2.0\n')
    with pytest.raises(ScenarioError, match=r"params = .*: must have at least 2 items, not 1"):
        read_spec(p, SensitivitySpec)


def test_small_study_on_the_cluster(tmp_path):
    p = tmp_path / "sens.toml"
    p.write_text(
        'base = "paper-circle"\nseeds = [1]\nsamples = 4\n'
        'metrics = ["final_band_error_rms_ft", "final_ring_radius_mean_ft"]\n'
        "[set]\nduration = 4.0\n"
        '[[params]]\nkey = "formation.d_c"\nlow = 8.0\nhigh = 12.0\n'
        '[[params]]\nkey = "formation.alpha_out"\nlow = 0.1\nhigh = 0.4\n'
    )
    out = tmp_path / "out"
    with connect(workers=2, dashboard=False) as client:
        res = run_sensitivity(p, out, client)
        again = run_sensitivity(p, out, client)
    assert res.runs == 16 and res.sweep.ran == 16 and again.sweep.ran == 0
    t = pd.read_parquet(out / "sobol.parquet")
    assert len(t) == 4 and set(t["param"]) == {"formation.d_c", "formation.alpha_out"}
    pd.testing.assert_frame_equal(t, again.indices)
    radius = t[t["metric"] == "final_ring_radius_mean_ft"].set_index("param")
    # the ring radius follows d_c far more than alpha_out over these ranges
    assert radius.loc["formation.d_c", "ST"] > radius.loc["formation.alpha_out", "ST"]
    assert (out / "sobol.png").is_file() and len(pd.read_parquet(out / "results.parquet")) == 16
