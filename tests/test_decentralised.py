"""Decentralised swarms, as a user runs them: limited sensing forms the paper's ring, an
estimated centre converges, the leader hands over within one step and the formation re-forms;
the recording holds the estimates and the leader; the scenario keys are checked.

Every number is computed here from the run directory's datasets (trajectory/, reference/),
independently of the metric code, and then compared with what metrics.json says.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from swarmfield.fields.formation import ring_radius
from swarmfield.metrics import angular_gaps
from swarmfield.result import Result
from swarmfield.run import run
from swarmfield.scenario.build import build_formation
from swarmfield.scenario.load import ScenarioError, load_scenario

ESTIMATED = [
    'sensing={range=15.0, noise=0.2, delay=0.1, loss=0.1, center="estimated"}',
    "leader={ids=[0]}",
]


def final_ring(res: Result, window: float = 10.0) -> tuple[float, float, float]:
    """(largest / smallest angular gap, mean radius ft, r* ft) over the final ``window`` s,
    about the reference centre, from the datasets."""
    traj, ref = res.trajectory(), res.reference().set_index("t")
    t_end = traj["t"].max()
    ratios, radii = [], []
    for t, g in traj[(traj["t"] >= t_end - window - 1e-9) & traj["alive"]].groupby("t"):
        c = ref.loc[t, ["center_x", "center_y"]].to_numpy(dtype=float)
        d = g[["x", "y"]].to_numpy() - c
        gaps = angular_gaps(np.arctan2(d[:, 1], d[:, 0]))
        ratios.append(gaps.max() / gaps.min())
        radii.append(np.hypot(d[:, 0], d[:, 1]).mean())
    return max(ratios), float(np.mean(radii)), ring_radius(build_formation(res.scenario))


def estimate_errors(res: Result) -> pd.Series:
    """Per recorded instant, the largest distance (ft) of a live robot's centre estimate from
    the reference centre."""
    traj = res.trajectory()
    m = traj[traj["alive"]].merge(res.reference()[["t", "center_x", "center_y"]], on="t")
    err = np.hypot(m["center_est_x"] - m["center_x"], m["center_est_y"] - m["center_y"])
    return err.groupby(m["t"]).max()


@pytest.fixture(scope="module")
def central():
    return run("paper-circle", plots=False)


@pytest.fixture(scope="module")
def ranged():
    return run("paper-circle", overrides=["sensing.range=8"], plots=False)


@pytest.fixture(scope="module")
def estimated():
    return run("paper-circle", overrides=ESTIMATED, plots=False)


@pytest.fixture(scope="module")
def leader_follower():
    return run("leader-follower", plots=False)


def test_a_range_of_8_ft_forms_the_ring_as_the_centralised_run_does(central, ranged):
    for res in (central, ranged):
        ratio, radius, target = final_ring(res)
        assert ratio < 1.5
        assert abs(radius - target) < 0.5
    assert ranged.scenario.sensing.range == 8.0 and ranged.scenario.sensing.center == "shared"
    a, b = final_ring(central), final_ring(ranged)
    assert abs(a[1] - b[1]) < 0.05  # the same ring, within 0.05 ft


def test_an_estimated_centre_converges_within_1_ft_after_30_s(estimated):
    err = estimate_errors(estimated)
    assert err.loc[0.0] > 5.0  # the followers start knowing nothing (estimate: where they stand)
    assert err[err.index >= 30.0 - 1e-9].max() <= 1.0
    ratio, radius, target = final_ring(estimated)
    assert ratio < 1.5
    # The 0.1 s delay of the heard positions pushes the ring out by 0.3 ft (a shared centre with
    # the same sensing: the same radius), so the ring sits 0.51 ft outside r*.
    assert abs(radius - target) < 0.6
    m = estimated.metrics
    assert m["center_estimate_within_1ft_s"] <= 30.0
    assert m["final_center_estimate_error_max_ft"] == pytest.approx(
        err[err.index >= m["duration_s"] - 10.0 - 1e-9].max()
    )
    assert m["leader_first"] == m["leader_last"] == 0 and m["leader_handovers"] == []


def test_the_leader_is_lost_at_mid_run_hands_over_within_one_step_and_re_forms(leader_follower):
    res = leader_follower
    sc = res.scenario
    t_loss = sc.events[0].at
    assert t_loss == pytest.approx(sc.duration / 2) and sc.events[0].remove == [sc.leader.ids[0]]
    ref = res.reference()
    before = ref[ref["t"] < t_loss - 1e-9]["leader"]
    after = ref[ref["t"] >= t_loss - 1e-9]
    assert (before == 2).all()
    assert (after["leader"] == 3).all()
    # The first recorded instant at the loss already names the new leader: 0 steps.
    assert after["t"].iloc[0] == pytest.approx(t_loss)
    (h,) = res.metrics["leader_handovers"]
    assert (h["from_id"], h["to_id"], h["t_s"]) == (2, 3, pytest.approx(t_loss))
    assert h["steps"] <= 1
    # Re-forms: the band error is back within 1.5x its value over the 5 s before the loss,
    # within 10 s, and stays there.
    band = res.series()["band_error_rms_ft"]
    t = band.index.to_numpy()
    pre = band[(t >= t_loss - 5.0 - 1e-9) & (t < t_loss - 1e-9)].mean()
    post = band[t >= t_loss - 1e-9]
    ok = (post <= 1.5 * pre).to_numpy()
    bad = np.flatnonzero(~ok)
    back = post.index[0 if bad.size == 0 else bad[-1] + 1] - t_loss
    assert ok[-1] and back <= 10.0
    assert h["recovered"] and h["recovery_time_s"] == pytest.approx(back)
    assert h["pre_loss_band_error_rms_ft"] == pytest.approx(pre)


def test_the_recording_holds_the_estimates_and_the_leader(estimated, central):
    traj = estimated.trajectory()
    assert {"center_est_x", "center_est_y"} <= set(traj.columns)
    assert "center_est_z" not in traj
    assert estimated.reference()["leader"].tolist() == [0] * len(estimated.reference())
    # The leader's own estimate is the reference centre (0, 0) once it has stepped.
    lead = traj[(traj["robot"] == 0) & (traj["t"] > 0)]
    assert np.abs(lead[["center_est_x", "center_est_y"]].to_numpy()).max() == 0.0
    # A centralised run: no estimate columns, the leader column null throughout.
    assert not any(c.startswith("center_est") for c in central.trajectory().columns)
    assert central.reference()["leader"].isna().all()
    assert "center_estimate_within_1ft_s" not in central.metrics
    assert "leader_handovers" not in central.metrics


def test_3d_estimates_record_center_est_z(tmp_path):
    res = run(
        "uav-ring-3d",
        overrides=[
            "duration=1.0",
            'sensing={range=40.0, center="estimated"}',
            "leader={ids=[0]}",
        ],
        plots=False,
    )
    traj = res.trajectory()
    assert {"center_est_x", "center_est_y", "center_est_z"} <= set(traj.columns)
    assert np.isfinite(res.series()["center_estimate_error_max_ft"]).all()


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (
            ["sensing={delay=0.015}"],
            "sensing.delay = 0.015: must be a whole multiple of dt = 0.01",
        ),
        (
            ['sensing={center="estimated"}'],
            'sensing.center = "estimated" needs [leader] ids = [...]',
        ),
        (
            ["sensing={range=8.0}", "leader={ids=[0]}"],
            '[leader] needs [sensing] center = "estimated"',
        ),
        (
            ['sensing={center="estimated"}', "leader={ids=[0, 10]}"],
            "leader.ids: unknown robot id 10; at t = 0 the ids are 0 to 9",
        ),
        (
            ['sensing={center="estimated", gain_center=100.0}', "leader={ids=[0]}"],
            "sensing.gain_center = 100.0: must be < 1/dt = 100 /s",
        ),
        (["sensing={gain_heading=150.0}"], "sensing.gain_heading = 150.0: must be < 1/dt = 100 /s"),
        (["sensing={loss=1.0}"], "sensing.loss"),
        (["sensing={range=-1.0}"], "sensing.range"),
    ],
)
def test_bad_sensing_is_a_one_line_error_naming_the_key(overrides, message):
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper-circle", overrides=overrides)
    text = str(info.value)
    assert message in text
    assert "\n" not in text.strip()


def test_estimate_errors_and_summary_by_hand():
    from swarmfield.metrics import estimate_errors, estimate_summary

    e = estimate_errors(np.array([[3.0, 4.0], [0.0, 1.0]]), np.array([0.0, 0.0]))
    assert e == {"center_estimate_error_max_ft": 5.0, "center_estimate_error_mean_ft": 3.0}
    assert estimate_errors(np.zeros((0, 2)), np.zeros(2)) == {}
    t = np.arange(0.0, 20.0, 1.0)
    worst = np.where(t < 6.0, 3.0, 0.5)
    worst[12] = 1.5  # one excursion: "stays within 1 ft" from t = 13 s
    series = pd.DataFrame(
        {"center_estimate_error_max_ft": worst, "center_estimate_error_mean_ft": worst / 2},
        index=pd.Index(t, name="t"),
    )
    s = estimate_summary(series, window=5.0)
    assert s["center_estimate_within_1ft_s"] == 13.0
    assert s["final_center_estimate_error_max_ft"] == 0.5
    assert estimate_summary(series.drop(columns=list(series.columns))) == {}


def test_leader_handovers_by_hand():
    from swarmfield.metrics import leader_handovers

    t = np.round(np.arange(0.0, 30.0, 0.5), 6)
    leader = np.where(t < 10.0, 4, np.where(t < 20.0, 7, -1)).astype(float)
    leader[leader < 0] = np.nan  # no leader left from 20 s
    ref = pd.DataFrame({"t": t, "leader": leader})
    band = np.full(t.size, 0.2)
    band[(t >= 10.0) & (t < 13.0)] = 1.0  # the loss at 9.8 s disturbs the band for 3 s
    band[t >= 20.0] = 2.0  # the last loss: never back
    series = pd.DataFrame({"band_error_rms_ft": band}, index=pd.Index(t, name="t"))
    m = leader_handovers(series, ref, dt=0.01, event_times=[9.8, 20.0])
    first, last = m["leader_handovers"]
    assert (first["from_id"], first["to_id"], first["t_s"]) == (4, 7, 9.8)
    assert first["steps"] == 20 and first["recorded_at_s"] == 10.0  # an upper bound: 0.2 s
    assert first["pre_loss_band_error_rms_ft"] == pytest.approx(0.2)
    assert first["recovered"] and first["recovery_time_s"] == pytest.approx(13.0 - 9.8)
    assert first["peak_band_error_rms_ft"] == 1.0
    assert (last["from_id"], last["to_id"], last["steps"]) == (7, None, 0)
    assert not last["recovered"] and last["recovery_time_s"] is None
    assert m["leader_handover_count"] == 2 and m["leader_handover_steps_max"] == 20
    assert m["leader_handover_recovery_time_max_s"] is None
    assert (m["leader_first"], m["leader_last"]) == (4, None)
    nobody = pd.DataFrame({"t": t, "leader": np.full(t.size, np.nan)})
    assert leader_handovers(series, nobody, dt=0.01) == {}


def test_the_plots_mark_the_leader_and_draw_the_estimate_errors(leader_follower):
    fig = leader_follower.plot()
    labels = [t.get_text() for t in fig.axes.get_legend().get_texts()]
    assert "leader (3)" in labels and "lost (1)" in labels
    assert "earlier band" not in labels  # a loss leaves the band as it was
    panels = [a.get_title() for a in leader_follower.plot_metrics().axes]
    assert "centre estimate error" in panels
