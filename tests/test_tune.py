"""Tuning with optuna on a LocalCluster: the study, the baseline, the best scenario, resume."""

from __future__ import annotations

import json

import pandas as pd
import pytest

import swarmfield
from swarmfield.sweep.cluster import connect
from swarmfield.sweep.spec import TuneSpec, read_spec, validate_spec
from swarmfield.sweep.tune import PENALTY, evaluate, run_tune

TUNE = """
base = "paper-circle"
seeds = [1]
trials = {trials}
[set]
duration = 20.0
[[params]]
key = "formation.alpha_in"
low = 0.5
high = 4.0
log = true
[objective]
[[objective.terms]]
metric = "time_to_converge_s"
missing = 20.0
[[objective.constraints]]
metric = "min_separation_ft"
min = 1.0
"""


@pytest.fixture(scope="module")
def client():
    with connect(workers=2, dashboard=False) as c:
        yield c


def spec(**objective):
    data = {
        "params": [{"key": "formation.d_c", "low": 5.0, "high": 15.0}],
        "objective": {
            "terms": [
                {"metric": "time_to_converge_s", "missing": 60.0},
                {"metric": "final_band_error_rms_ft", "weight": 10.0},
            ],
            "constraints": [{"metric": "min_separation_ft", "min": 1.0}],
            **objective,
        },
    }
    return validate_spec(data, TuneSpec)


def row(t, err, sep, status="ok"):
    return {
        "status": status,
        "time_to_converge_s": t,
        "final_band_error_rms_ft": err,
        "min_separation_ft": sep,
    }


def test_objective_weights_missing_constraints_and_aggregate():
    ev = evaluate([row(10.0, 0.2, 2.0), row(None, 0.4, 1.5)], spec())
    assert ev.feasible and ev.objective == pytest.approx(((10 + 2) + (60 + 4)) / 2)
    assert ev.value == ev.objective
    worst = evaluate([row(10.0, 0.2, 2.0), row(None, 0.4, 1.5)], spec(aggregate="max"))
    assert worst.objective == pytest.approx(64.0)
    bad = evaluate([row(10.0, 0.2, 2.0), row(8.0, 0.1, 0.5)], spec())
    assert not bad.feasible and bad.violation == [pytest.approx(0.5)]
    assert bad.value == pytest.approx(PENALTY + (12 + 9) / 2) and "min_separation_ft" in bad.reason
    failed = evaluate([row(10.0, 0.2, 2.0), {"status": "error", "error": "boom"}], spec())
    assert not failed.feasible and failed.objective is None and "boom" in failed.reason
    no_missing = validate_spec(
        {
            "params": [{"key": "formation.d_c", "low": 5.0, "high": 15.0}],
            "objective": {"terms": [{"metric": "time_to_converge_s"}]},
        },
        TuneSpec,
    )
    ev = evaluate([row(None, 0.2, 2.0)], no_missing)
    assert not ev.feasible and "time_to_converge_s is missing" in ev.reason


def test_tune_finds_no_worse_than_the_baseline_writes_and_resumes(tmp_path, client):
    path = tmp_path / "tune.toml"
    path.write_text(TUNE.format(trials=6))
    out = tmp_path / "out"
    res = run_tune(path, out, client)
    study = pd.read_parquet(out / "study.parquet")
    assert len(study) == 6 and study["trial"].tolist() == list(range(6))
    base = study[study["baseline"]].iloc[0]
    assert base["trial"] == 0 and base["formation.alpha_in"] == 1.0  # Table I alpha_C
    table_i = swarmfield.simulate(
        "paper-circle", tmp_path / "ref", plots=False, overrides=["duration=20.0"]
    ).metrics
    assert base["objective"] == table_i["time_to_converge_s"]
    assert res.best is not None and res.best["objective"] <= base["objective"]
    assert study["formation.alpha_in"].between(0.5, 4.0).all()
    best = swarmfield.load_scenario(out / "best.toml")
    assert best.formation.alpha_in == res.best["formation.alpha_in"]
    assert best.name == "paper-circle-tuned" and best.duration == 20.0
    summary = json.loads((out / "best.json").read_text())
    assert summary["trials"] == 6 and summary["baseline"]["trial"] == 0
    runs = pd.read_parquet(out / "results.parquet")
    assert len(runs) == 6 and set(runs["trial"]) == set(range(6))
    assert (out / "search.png").is_file()

    path.write_text(TUNE.format(trials=8))  # more trials: the study goes on
    more = run_tune(path, out, client)
    assert len(more.study) == 8
    pd.testing.assert_frame_equal(
        more.study.iloc[:6].reset_index(drop=True), study.reset_index(drop=True)
    )
    again = run_tune(path, out, client)  # nothing left to do
    assert len(again.study) == 8 and len(pd.read_parquet(out / "results.parquet")) == 8


def test_tune_file_errors_name_the_key(tmp_path):
    path = tmp_path / "tune.toml"
    path.write_text(TUNE.format(trials=6).replace("formation.alpha_in", "formation.alpha_inn"))
    with pytest.raises(Exception, match=r"params\[0\]\.key .* did you mean 'formation.alpha_in'"):
        read_spec(path, TuneSpec)
    path.write_text(TUNE.format(trials=6).replace("min = 1.0", ""))
    with pytest.raises(Exception, match="give min, max or both"):
        read_spec(path, TuneSpec)


def test_search_plot_title_is_wrapped_inside_the_figure():
    # A long objective with constraints used to run off both edges of search.png.
    from swarmfield.sweep.plots import plot_search

    study = pd.DataFrame(
        {
            "trial": [0, 1, 2],
            "objective": [3.0, 2.0, 1.0],
            "value": [3.0, 2.0, 1.0],
            "feasible": [True, False, True],
            "baseline": [True, False, False],
            "avoidance.distance": [3.0, 5.0, 7.0],
        }
    )
    title = "tpe search, 3 trials: minimise 1·final_band_coverage_gap_max_deg subject to " + (
        ", ".join(f"metric_number_{k} ≥ 1" for k in range(8))
    )
    fig = plot_search(study, ["avoidance.distance"], title).figure
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    box = fig._suptitle.get_window_extent(renderer)
    assert "\n" in fig._suptitle.get_text()
    assert box.x0 >= 0 and box.x1 <= fig.bbox.width
