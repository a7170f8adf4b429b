"""Security: scenario files are data, checkpoints are never unpickled, and
nothing in a scenario or a manifest can make swarmfield write outside its run directory."""

from __future__ import annotations

import io
import json
import typing

import numpy as np
import pytest
from pydantic import BaseModel
from typer.testing import CliRunner

from swarmfield.cli import app
from swarmfield.record.atomic import sha256_file
from swarmfield.record.recorder import read_manifest
from swarmfield.run import OutputDirError, RunInterrupted, run
from swarmfield.scenario.load import ScenarioError, load_scenario
from swarmfield.scenario.schema import Scenario

runner = CliRunner()
SMALL = {"swarm": {"count": 3, "vehicle": "point"}, "duration": 0.3}


@pytest.mark.parametrize(
    "tag",
    [
        "!!python/object/apply:os.system",
        "!!python/object/new:os.system",
        "!!python/name:os.system",
        "!!python/object:builtins.dict",
    ],
)
def test_yaml_python_tags_are_refused_and_never_run(tmp_path, tag):
    flag = tmp_path / "pwned"
    doc = tmp_path / "evil.yaml"
    doc.write_text(f'swarm: {tag} ["touch {flag}"]\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(doc)
    name = tag.split(" ")[0]
    assert str(info.value) == (
        f"{doc}: YAML tag {name!r} at line 1 is not allowed; scenario files hold plain data "
        "(numbers, strings, lists, tables) only"
    )
    assert not flag.exists()


def test_cli_refuses_a_yaml_tag_with_exit_2(tmp_path):
    doc = tmp_path / "evil.yaml"
    doc.write_text("swarm: !!python/object/apply:os.getcwd []\n")
    res = runner.invoke(app, ["run", str(doc), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "is not allowed" in res.output
    assert "Traceback" not in res.output and not (tmp_path / "o").exists()


class _Boom:
    """Writes a file when unpickled (what a malicious checkpoint would do)."""

    target = ""

    def __reduce__(self):
        return (open, (self.target, "w"))


def test_a_checkpoint_with_a_pickle_is_refused_and_never_loaded(tmp_path, monkeypatch):
    out = tmp_path / "run"
    from swarmfield import run as run_module
    from swarmfield.record.recorder import Recorder

    class Stop(Recorder):
        def frame(self, **kw):
            super().frame(**kw)
            if kw["step"] == 12:
                import os
                import signal

                os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(run_module, "Recorder", Stop)
    with pytest.raises(RunInterrupted):
        run({**SMALL, "record_every": 0.01, "record": {"chunk_frames": 5}}, out, plots=False)
    monkeypatch.undo()
    m = read_manifest(out)
    ck = out / m["checkpoint"]["file"]
    with np.load(ck) as z:
        arrays = {k: z[k] for k in z.files}
    flag = tmp_path / "pwned"
    _Boom.target = str(flag)
    arrays["x"] = np.array([_Boom()], dtype=object)
    buf = io.BytesIO()
    np.savez(buf, **arrays)  # allow_pickle is on for saving: the file now holds a pickle
    ck.write_bytes(buf.getvalue())
    m["checkpoint"]["sha256"] = sha256_file(ck)  # a consistent, but malicious, run directory
    (out / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(OutputDirError) as info:
        run(out=out, resume=True, plots=False)
    assert str(info.value).startswith(f"--resume {out}: {ck}: cannot read the checkpoint (")
    assert "allow_pickle=False" in str(info.value)
    assert not flag.exists()


def test_out_refuses_a_non_empty_directory_that_is_not_a_run(tmp_path):
    d = tmp_path / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("keep me")
    args = ["run", "--set", "swarm.count=3", "--set", "swarm.vehicle=point", "--duration", "0.2"]
    res = runner.invoke(app, [*args, "--out", str(d), "--no-plots"])
    assert res.exit_code == 2
    assert res.output.strip() == (
        f"error: --out {d}: directory is not empty and is not a swarmfield run; "
        "use --force to write into it"
    )
    assert sorted(p.name for p in d.iterdir()) == ["notes.txt"]
    res = runner.invoke(app, [*args, "--out", str(d), "--no-plots", "--force"])
    assert res.exit_code == 0, res.output
    assert (d / "notes.txt").read_text() == "keep me"  # --force touches only our own names
    assert read_manifest(d)["complete"] is True
    # A run directory is not replaced without --force …
    res = runner.invoke(app, [*args, "--out", str(d), "--no-plots"])
    assert res.exit_code == 2 and "--force" in res.output and "--resume" in res.output
    # … and with it, only our own names are replaced; other files stay.
    res = runner.invoke(app, [*args, "--out", str(d), "--no-plots", "--force"])
    assert res.exit_code == 0 and (d / "notes.txt").read_text() == "keep me"


def test_a_manifest_naming_a_file_outside_the_run_is_refused(tmp_path):
    out = tmp_path / "run"
    run(SMALL, out, plots=False)
    outside = tmp_path / "outside.parquet"
    outside.write_bytes(b"precious")
    m = json.loads((out / "manifest.json").read_text())
    m["complete"] = False
    m["datasets"]["trajectory"][0]["file"] = "trajectory/../../outside.parquet"
    (out / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(OutputDirError) as info:
        run(out=out, resume=True, plots=False)
    assert str(info.value) == (
        f"--resume {out}: {out / 'manifest.json'}: names "
        "'trajectory/../../outside.parquet', not a chunk of this run"
    )
    assert outside.read_bytes() == b"precious"


@pytest.mark.parametrize("name", ["../x", "a/b", "/abs", ".hidden", "..", "x\\y", "", "a" * 101])
def test_scenario_name_cannot_be_a_path(name):
    with pytest.raises(ScenarioError) as info:
        load_scenario({**SMALL, "name": name})
    assert str(info.value).startswith("name = ")


def _string_keys(model: type[BaseModel], prefix: str = "") -> set[str]:
    """Dotted paths of every key whose value may be free text (a str that is no Literal)."""
    found: set[str] = set()

    def walk(annotation, path):
        origin = typing.get_origin(annotation)
        if annotation is str:
            found.add(path)
        elif isinstance(annotation, type) and issubclass(annotation, BaseModel):
            found.update(_string_keys(annotation, path + "."))
        elif origin is typing.Literal:
            return
        elif origin is dict:
            found.add(path + "{}")  # keys of a mapping
        else:
            for arg in typing.get_args(annotation):
                walk(arg, path)

    for key, field in model.model_fields.items():
        walk(field.annotation, prefix + key)
    return found


def test_no_scenario_key_but_name_can_reach_the_filesystem():
    # ``description`` is free text that is only ever written into files, never used as a
    # path; ``name`` and ``swarm.groups.name`` are restricted by their pattern (the group's
    # name is written into the trajectory's ``group`` column, never into a path);
    # ``events.remove_group`` and ``events.add.group`` must name one of those groups;
    # ``events.set`` keys are key paths into the scenario, checked against the schema. A new
    # str key fails here until it is reviewed.
    assert _string_keys(Scenario) <= {
        "name",
        "description",
        "events.set{}",
        "swarm.groups.name",
        "events.remove_group",
        "events.add.group",
    }


def test_group_names_are_restricted_and_events_must_name_a_group():
    from swarmfield.scenario.load import ScenarioError, load_scenario

    base = {"swarm": {"groups": [{"name": "a", "count": 2, "vehicle": "point"}]}}
    bad = {"swarm": {"groups": [{"name": "../x", "count": 2, "vehicle": "point"}]}}
    with pytest.raises(ScenarioError, match="swarm.groups"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="unknown group '../x'"):
        load_scenario({**base, "events": [{"at": 1.0, "remove_group": "../x"}]})
    with pytest.raises(ScenarioError, match="unknown group 'b'"):
        load_scenario({**base, "events": [{"at": 1.0, "add": {"count": 1, "group": "b"}}]})


def test_default_out_is_inside_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["run", "--set", "swarm.count=2", "--duration", "0.1", "--no-plots"])
    assert res.exit_code == 0, res.output
    (made,) = (tmp_path / "runs").iterdir()
    assert made.name.startswith("paper-circle-")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs"]
