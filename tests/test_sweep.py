"""Sweep files, points, seeds, the run task and the crash-safe row store (no cluster)."""

from __future__ import annotations

import json

import pyarrow.parquet as pq
import pytest

import swarmfield
from swarmfield.scenario.load import ScenarioError
from swarmfield.simulation import NonFiniteStateError
from swarmfield.sweep.driver import Plan, results_rows, sweep_plan
from swarmfield.sweep.spec import SweepSpec, read_spec, sweep_points, validate_spec
from swarmfield.sweep.store import RowStore
from swarmfield.sweep.task import RunConfig, derive_seed, metric_columns, run_key, run_one

ISSUE_FORM = """
base = "paper-circle"
seeds = 4
[set]
duration = 30.0
[[axes]]
key = "avoidance.distance"
values = [4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
"""


def spec_file(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_the_issue_form_gives_24_runs_with_shared_derived_seeds(tmp_path):
    spec = read_spec(spec_file(tmp_path, ISSUE_FORM), SweepSpec)
    plan = sweep_plan(spec, tmp_path)
    runs = plan.runs()
    assert len(runs) == 24 and len({r.key for r in runs}) == 24
    assert plan.scenario["duration"] == 30.0 and plan.keys == ["avoidance.distance"]
    assert [r.values["avoidance.distance"] for r in runs[::4]] == [4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
    seeds = [r.seed for r in runs[:4]]
    assert len(set(seeds)) == 4 and all(0 <= s < 2**63 for s in seeds)
    # the same four starts at every point (common random numbers), reproducibly
    assert all([r.seed for r in runs[4 * p : 4 * p + 4]] == seeds for p in range(6))
    assert seeds == [derive_seed(0, k) for k in range(4)]
    again = sweep_plan(read_spec(spec_file(tmp_path, ISSUE_FORM, "t.toml"), SweepSpec))
    assert [r.key for r in again.runs()] == [r.key for r in runs]


def test_seed_per_point_and_explicit_seeds(tmp_path):
    per = validate_spec(
        {
            "seeds": 2,
            "seed": 7,
            "seed_per_point": True,
            "axes": [{"key": "formation.d_c", "values": [9.0, 11.0]}],
        },
        SweepSpec,
    )
    runs = sweep_plan(per).runs()
    assert len({r.seed for r in runs}) == 4
    assert runs[2].seed == derive_seed(7, 0, 1)
    listed = validate_spec(
        {"seeds": [1, 5], "axes": [{"key": "formation.d_c", "values": [9.0, 11.0]}]}, SweepSpec
    )
    assert [r.seed for r in sweep_plan(listed).runs()] == [1, 5, 1, 5]


def test_no_axes_runs_the_base_once_per_seed():
    plan = sweep_plan(validate_spec({"seeds": 3}, SweepSpec))
    assert [r.values for r in plan.runs()] == [{}, {}, {}] and plan.keys == []
    assert len({r.seed for r in plan.runs()}) == 3


def test_grid_random_and_zip_points():
    spec = validate_spec(
        {
            "axes": [
                {"key": "formation.d_c", "grid": {"start": 8.0, "stop": 12.0, "num": 3}},
                {"key": "avoidance.distance", "grid": {"start": 4.0, "stop": 5.0, "step": 0.5}},
            ]
        },
        SweepSpec,
    )
    pts = sweep_points(spec)
    assert len(pts) == 9 and pts[0] == {"formation.d_c": 8.0, "avoidance.distance": 4.0}
    assert pts[-1] == {"formation.d_c": 12.0, "avoidance.distance": 5.0}
    rnd = {"key": "formation.alpha_in", "random": {"low": 0.5, "high": 2.0, "count": 4, "seed": 3}}
    zipped = validate_spec(
        {"combine": "zip", "axes": [rnd, {"key": "swarm.count", "values": [4, 5, 6, 7]}]},
        SweepSpec,
    )
    z = sweep_points(zipped)
    assert [p["swarm.count"] for p in z] == [4, 5, 6, 7]
    assert all(0.5 <= p["formation.alpha_in"] <= 2.0 for p in z)
    assert z == sweep_points(zipped)  # the seed makes the draw reproducible
    bad = validate_spec(
        {"combine": "zip", "axes": [rnd, {"key": "swarm.count", "values": [4, 5]}]}, SweepSpec
    )
    with pytest.raises(ScenarioError, match="the axes need as many values each"):
        sweep_points(bad)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            '[[axes]]\nkey = "avoidance.distanse"\nvalues = [1.0]\n',
            'axes[0].key = "avoidance.distanse": unknown scenario key; did you mean '
            "'avoidance.distance'?",
        ),
        ('[[axes]]\nkey = "avoidance"\nvalues = [1.0]\n', "avoidance is a table"),
        ('[[axes]]\nkey = "seed"\nvalues = [1]\n', "the run seed comes from `seeds`"),
        (
            '[[axes]]\nkey = "formation.d_c"\nvalues = [1.0]\ngrid = {start = 1.0, stop = 2.0, '
            "num = 2}\n",
            "give exactly one of values, grid, random",
        ),
        ('seeds = "4"\n[[axes]]\nkey = "formation.d_c"\nvalues = [1.0]\n', "seeds"),
        (
            'sedes = 4\n[[axes]]\nkey = "formation.d_c"\nvalues = [1.0]\n',
            "sedes: unknown key; did you mean 'seeds'?",
        ),
        ('combine = "cross"\n', 'combine = "cross": must be one of "product", "zip"'),
        (
            '[[axes]]\nkey = "formation.d_c"\nvalues = [1.0]\n[[axes]]\nkey = "formation.d_c"\n'
            "values = [2.0]\n",
            "is also varied by axes[0].key",
        ),
    ],
)
def test_bad_spec_is_one_line_naming_the_key(tmp_path, text, message):
    with pytest.raises(ScenarioError) as info:
        read_spec(spec_file(tmp_path, text), SweepSpec)
    assert message in str(info.value) and "\n" not in str(info.value)
    assert str(info.value).startswith(str(tmp_path / "s.toml"))


def test_bad_base_or_set_is_refused_before_running(tmp_path):
    spec = read_spec(
        spec_file(
            tmp_path, '[set]\nduration = -1.0\n[[axes]]\nkey = "formation.d_c"\nvalues = [1.0]\n'
        ),
        SweepSpec,
    )
    with pytest.raises(ScenarioError, match=r"base with \[set\] 'paper-circle': duration"):
        sweep_plan(spec, tmp_path)
    spec = validate_spec(
        {"base": "no-such.toml", "axes": [{"key": "formation.d_c", "values": [1.0]}]}, SweepSpec
    )
    with pytest.raises(ScenarioError, match="no such scenario file"):
        sweep_plan(spec, tmp_path)


def test_base_file_is_read_relative_to_the_spec(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "mine.toml").write_text('name = "mine"\n[swarm]\ncount = 3\n')
    p = spec_file(
        tmp_path / "sub", 'base = "mine.toml"\n[[axes]]\nkey = "swarm.count"\nvalues = [3, 4]\n'
    )
    plan = sweep_plan(read_spec(p, SweepSpec), p.parent)
    assert plan.scenario["name"] == "mine"


# -- run_one ----------------------------------------------------------------------------------


def short_circle(**extra):
    data = swarmfield.load_scenario("paper-circle").to_dict()
    data["duration"] = 2.0
    data.update(extra)
    return data


def test_run_one_row_has_values_seed_status_and_the_metrics(tmp_path, monkeypatch):
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    values = {"avoidance.distance": 5.0}
    row = run_one(RunConfig(short_circle(), values, run_key(values, 3)), 3)
    assert row["status"] == "ok" and row["error"] is None and row["seed"] == 3
    assert row["avoidance.distance"] == 5.0 and row["wall_time_s"] > 0
    direct = swarmfield.simulate(
        short_circle(),
        tmp_path / "direct",
        overrides=["avoidance.distance=5.0", "seed=3"],
        plots=False,
    ).metrics
    expect = metric_columns(direct)
    assert expect["min_separation_ft"] == row["min_separation_ft"]
    assert {k: row[k] for k in expect} == expect  # metrics as metrics.json computes them
    assert not [p for p in tmp_path.iterdir() if p.name.startswith("swarmfield-run-")]


def test_run_one_bad_value_is_an_error_row():
    row = run_one(RunConfig(short_circle(), {"avoidance.distance": -1.0}, "k"), 1)
    assert row["status"] == "error"
    assert row["error"].startswith("avoidance.distance = -1.0: must be")
    assert "time_to_converge_s" not in row and row["avoidance.distance"] == -1.0


def test_run_one_divergence_is_an_error_row(monkeypatch):
    def diverge(*args, **kwargs):
        raise NonFiniteStateError("robot 2 has a non-finite state at t = 0.51 s; run stopped")

    monkeypatch.setattr(swarmfield, "simulate", diverge)
    row = run_one(RunConfig(short_circle(), {}, "k"), 1)
    assert row["status"] == "error"
    assert row["error"] == "robot 2 has a non-finite state at t = 0.51 s; run stopped"


def test_run_one_records_warnings(monkeypatch):
    import warnings

    def warn(*args, **kwargs):
        warnings.warn("spacing is infeasible", UserWarning, stacklevel=1)
        warnings.warn("spacing is infeasible", UserWarning, stacklevel=1)
        raise ValueError("and then it failed")

    monkeypatch.setattr(swarmfield, "simulate", warn)
    row = run_one(RunConfig(short_circle(), {}, "k"), 1)
    assert row["warnings"] == "spacing is infeasible"
    assert row["status"] == "error" and row["error"] == "ValueError: and then it failed"


def test_run_one_keeps_the_run_directory_when_asked(tmp_path):
    row = run_one(RunConfig(short_circle(), {}, "k", str(tmp_path / "kept")), 1)
    assert row["status"] == "ok" and row["run_dir"] == str(tmp_path / "kept")
    m = json.loads((tmp_path / "kept" / "metrics.json").read_text())
    assert m["min_separation_ft"] == row["min_separation_ft"]


def test_metric_columns_flatten_tables_and_drop_lists():
    cols = metric_columns(
        {
            "scenario": "x",
            "status": "complete",
            "a_ft": 1.0,
            "rec": {"n": 2, "events": [1]},
            "none": None,
        }
    )
    assert cols == {"a_ft": 1.0, "rec.n": 2, "none": None}


# -- the row store ------------------------------------------------------------------------------


def meta(kind="sweep", scenario=None):
    return {"kind": kind, "context": {"kind": kind, "scenario": scenario or {"a": 1}}}


def test_store_commits_chunks_and_last_wins(tmp_path):
    with RowStore(tmp_path / "d") as store:
        store.open(meta())
        store.commit([{"run_key": "a", "status": "error", "error": "x"}])
        store.commit(
            [{"run_key": "b", "status": "ok", "m": 1.0}, {"run_key": "a", "status": "ok", "m": 2.0}]
        )
        # a write that a crash interrupted leaves a dot-file that is never read
        (store.rows_dir / ".part-000009.parquet.123.tmp").write_bytes(b"partial")
        rows = store.load()
    assert set(rows) == {"a", "b"} and rows["a"]["status"] == "ok" and rows["a"]["m"] == 2.0


def test_store_refuses_another_sweep_a_foreign_dir_and_a_second_writer(tmp_path):
    d = tmp_path / "d"
    with RowStore(d) as store:
        store.open(meta())
        store.commit([{"run_key": "a", "status": "ok"}])
        with pytest.raises(ScenarioError, match="another process is writing"):
            RowStore(d).open(meta())
    with pytest.raises(ScenarioError, match="of another base scenario"):
        RowStore(d).open(meta(scenario={"a": 2}))
    with RowStore(d) as store:  # --force discards the other sweep's rows
        store.open(meta(scenario={"a": 2}), force=True)
        assert store.load() == {}
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "notes.txt").write_text("mine")
    with pytest.raises(ScenarioError, match="not a sweep directory"):
        RowStore(tmp_path / "foreign").open(meta())


def test_store_compacts_many_chunks_without_losing_a_row(tmp_path, monkeypatch):
    monkeypatch.setattr("swarmfield.sweep.store.COMPACT_AT", 4)
    with RowStore(tmp_path / "d") as store:
        store.open(meta())
        for k in range(11):
            store.commit([{"run_key": f"r{k}", "status": "ok", "m": float(k)}])
        assert len(list(store.rows_dir.glob("part-*.parquet"))) <= 5
        rows = store.load()
    assert sorted(rows) == sorted(f"r{k}" for k in range(11))


def test_results_follow_the_plan_and_mixed_types_survive(tmp_path):
    plan = Plan("sweep", {"x": 1}, ["k"], [{"k": 1.0}, {"k": "auto"}], seeds=1)
    runs = plan.runs()
    done = {
        runs[1].key: {"run_key": runs[1].key, "k": "auto", "status": "ok"},
        runs[0].key: {"run_key": runs[0].key, "k": 1.0, "status": "ok"},
    }
    rows = results_rows(runs, done)
    assert [r["run"] for r in rows] == [0, 1]
    with RowStore(tmp_path / "d") as store:
        store.open(meta())
        path = store.write_results(rows)
    t = pq.read_table(path)
    assert t.column("k").to_pylist() == ["1.0", "auto"]
