"""Bad input gets one clear line: the key path, the value, what is allowed.

Most cases go through the library (``load_scenario`` / ``read_file`` / ``apply_overrides``) and
assert the whole message; a few go through the CLI (exit status 2, one line, no traceback,
``--debug`` shows it).
"""

from __future__ import annotations

import copy
import re
import subprocess
import sys
import typing

import pytest
from pydantic import BaseModel
from typer.testing import CliRunner

from swarmfield.cli import app
from swarmfield.scenario.load import ScenarioError, apply_overrides, load_scenario, read_file
from swarmfield.scenario.schema import Scenario

runner = CliRunner()
BASE = {"swarm": {"count": 3, "vehicle": "point"}, "duration": 1.0}


def with_keys(**updates):
    """BASE with dotted keys (``formation__alpha`` → formation.alpha) set or replaced."""
    data = copy.deepcopy(BASE)
    for dotted, value in updates.items():
        parts = dotted.split("__")
        node = data
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return data


def message(data) -> str:
    with pytest.raises(ScenarioError) as info:
        load_scenario(data)
    text = str(info.value)
    assert "\n" not in text and "Traceback" not in text
    return text


# (case id, scenario dict, the whole expected message)
CASES = [
    ("alpha-zero", with_keys(formation__alpha=0), "formation.alpha = 0: must be > 0"),
    ("beta-negative", with_keys(formation__beta=-1.5), "formation.beta = -1.5: must be > 0"),
    ("omega-zero", with_keys(avoidance__omega=0.0), "avoidance.omega = 0.0: must be > 0"),
    (
        "attract-omega",
        with_keys(attraction__omega=-0.05),
        "attraction.omega = -0.05: must be > 0",
    ),
    ("dt-zero", with_keys(dt=0), "dt = 0: must be > 0"),
    ("dt-nan", with_keys(dt=float("nan")), "dt = nan: must be a finite number"),
    (
        "dt-above-vehicle-limit",
        with_keys(swarm__vehicle="rc_truck", dt=0.02, record_every=0.1),
        "dt = 0.02: must be <= 0.0125 s, the largest step the 'rc_truck' vehicle integrates "
        "stably (see its max_dt)",
    ),
    (
        "dt-above-unicycle-limit",
        with_keys(swarm__vehicle="unicycle", dt=0.2, record_every=0.2),
        "dt = 0.2: must be <= 0.1 s, the largest step the 'unicycle' vehicle integrates "
        "stably (see its max_dt)",
    ),
    ("count-zero", with_keys(swarm__count=0), "swarm.count = 0: must be >= 1"),
    ("count-float", with_keys(swarm__count=10.0), "swarm.count = 10.0: must be an integer"),
    (
        "position-nan",
        {"swarm": {"positions": [[0.0, 0.0], [float("nan"), 1.0]]}},
        "swarm.positions[1][0] = nan: must be a finite number",
    ),
    (
        "position-inf",
        {"swarm": {"positions": [[0.0, float("inf")]]}},
        "swarm.positions[0][1] = inf: must be a finite number",
    ),
    (
        "position-too-far",
        {"swarm": {"positions": [[1e13, 0.0]]}},
        "swarm.positions[0][0] = 1e+13: must be <= 1e+12",
    ),
    (
        "position-not-a-pair",
        {"swarm": {"positions": [[0.0, 0.0], [1.0]]}},
        "swarm.positions[1] = [1.0]: must have at least 2 items, not 1",
    ),
    ("duration-below-dt", with_keys(duration=0.001), "duration = 0.001: must be >= dt = 0.01"),
    (
        "too-many-steps",
        with_keys(duration=1e9, dt=1e-4, record_every=1.0),
        "duration = 1000000000.0: must be <= 1e+12 steps of dt = 0.0001 (it is 1e+13)",
    ),
    (
        "record-every-not-multiple",
        with_keys(record_every=0.015),
        "record_every = 0.015: must be a whole multiple of dt = 0.01 (e.g. 0.02)",
    ),
    (
        "unknown-table",
        {**BASE, "formaton": {"alpha": 1.0}},
        "formaton: unknown key; did you mean 'formation'?",
    ),
    (
        "unknown-key",
        with_keys(formation__alpah=2.0),
        "formation.alpah: unknown key; did you mean 'alpha'?",
    ),
    (
        "unknown-key-no-match",
        with_keys(record__zzz=1),
        "record.zzz: unknown key; allowed keys: chunk_frames",
    ),
    (
        "exclusive-spawn-positions",
        {"swarm": {"spawn": {"radius": 3.0}, "positions": [[0.0, 0.0]]}},
        "swarm.spawn and swarm.positions are mutually exclusive; give one",
    ),
    (
        "count-positions-disagree",
        {"swarm": {"count": 5, "positions": [[0.0, 0.0]] * 1000}},
        "swarm.count = 5 but swarm.positions has 1000 rows",
    ),
    (
        "union-number-or-auto-range",
        with_keys(avoidance__distance=-3),
        'avoidance.distance = -3: must be a number > 0 or "auto"',
    ),
    (
        "union-number-or-auto-typo",
        with_keys(avoidance__distance="atuo"),
        'avoidance.distance = "atuo": must be a number or "auto"; did you mean \'auto\'?',
    ),
    (
        "union-number-or-auto-list",
        with_keys(avoidance__distance=[6.0]),
        'avoidance.distance = [6.0]: must be a number or "auto"',
    ),
    (
        "union-heading",
        with_keys(swarm__spawn={"heading": "rnd"}),
        'swarm.spawn.heading = "rnd": must be "random" or a number; did you mean \'random\'?',
    ),
    (
        "literal-typo",
        with_keys(swarm__vehicle="rc-truck"),
        'swarm.vehicle = "rc-truck": must be one of "point", "unicycle", "rc_truck", "uav"; '
        "did you mean 'rc_truck'?",
    ),
    (
        "string-for-number",
        with_keys(dt="0.01"),
        'dt = "0.01": must be a number, not a string; write it as a bare number, e.g. 0.01',
    ),
    ("bool-for-number", with_keys(dt=True), "dt = true: must be a number"),
    (
        "string-for-bool",
        with_keys(avoidance__enabled="yes"),
        'avoidance.enabled = "yes": must be true or false',
    ),
    (
        "missing-obstacle-radius",
        with_keys(obstacles=[{"center": [0.0, 0.0]}]),
        "obstacles[0].radius: required key is missing",
    ),
    ("missing-swarm", {"duration": 3.0}, "swarm: required key is missing"),
    ("table-is-a-value", with_keys(formation=5), "formation = 5: must be a table"),
    (
        "vector-too-long",
        with_keys(formation__center=[1, 2, 3]),
        "formation.center = [1.0, 2.0, 3.0]: needs 2 coordinates for dim = 2 (set dim = 3 for 3D)",
    ),
    (
        "name-path",
        with_keys(name="../x"),
        "name = \"../x\": must be 1 to 100 letters, digits, '_', '.' or '-', not starting with "
        "'.' (the name labels files; it is never a path)",
    ),
    (
        "vehicle-key-of-other-model",
        with_keys(vehicle={"wheelbase": 1.0}),
        "vehicle.wheelbase = 1.0: not a parameter of the 'point' vehicle (swarm.vehicle); "
        "'point' takes kappa, max_speed",
    ),
    (
        "exact-sum-with-cell-list",
        with_keys(avoidance__tol=0.0, avoidance__algorithm="celllist"),
        'avoidance.tol = 0: an exact sum needs avoidance.algorithm = "allpairs" '
        "(got 'celllist' with up to 3 robots); or give tol > 0",
    ),
    (
        "repeated-waypoint",
        with_keys(path={"waypoints": [[1.0, 1.0], [1.0, 1.0]], "speed": 1.0}),
        "path.waypoints: waypoints 0 and 1 are the same point [1.0, 1.0]",
    ),
    (
        "seed-negative",
        with_keys(seed=-1),
        "seed = -1: must be >= 0",
    ),
    (
        "several-problems-counted",
        with_keys(formation__alpha=0, formation__beta=0),
        "formation.alpha = 0: must be > 0 (and 1 more problem)",
    ),
    (
        "unknown-key-reported-first",
        with_keys(formation__alpha=0, formation__alpah=1.0),
        "formation.alpah: unknown key; did you mean 'alpha'? (and 1 more problem)",
    ),
]


@pytest.mark.parametrize(("data", "expected"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_scenario_message(data, expected):
    assert message(data) == expected


# -- every bounded number of the schema, just outside its range --------------------------------

#: What a table needs to be valid around the key under test (the longest prefix applies).
CONTEXT = {
    "path": {"path": {"waypoints": [[0.0, 0.0], [10.0, 0.0]], "speed": 1.0}},
    "obstacles[0]": {"obstacles": [{"center": [5.0, 5.0], "radius": 1.0}]},
    "events[0]": {"events": [{"at": 0.5, "scatter": {"radius": 1.0}}]},
    "events[0].add": {"events": [{"at": 0.5, "add": {"count": 1}}]},
}
SYMBOL = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}


def _bounds(annotation, info) -> list[tuple[str, float]]:
    metas = list(info.metadata)

    def walk(a):
        if typing.get_origin(a) is typing.Annotated:
            for m in a.__metadata__:
                metas.extend(getattr(m, "metadata", None) or [m])
            walk(typing.get_args(a)[0])
        elif typing.get_origin(a) is not list:
            for x in typing.get_args(a):
                walk(x)

    walk(annotation)
    return [
        (op, getattr(m, op))
        for m in metas
        for op in SYMBOL
        if isinstance(getattr(m, op, None), int | float)
    ]


def _scalar(annotation) -> type | None:
    """int or float for a number key (possibly optional or a union with a literal)."""
    if typing.get_origin(annotation) is typing.Annotated:
        return _scalar(typing.get_args(annotation)[0])
    if annotation in (int, float):
        return annotation
    if typing.get_origin(annotation) is list:
        return None
    kinds = [k for k in (_scalar(a) for a in typing.get_args(annotation)) if k is not None]
    return kinds[0] if kinds else None


def bounded_keys(model: type[BaseModel] = Scenario, prefix: str = ""):
    """(key path, int/float, bound op, bound) of every bounded number key of the schema."""
    for name, f in model.model_fields.items():
        path = f"{prefix}{name}"
        args = (f.annotation, *typing.get_args(f.annotation))
        tables = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
        if tables:
            listed = typing.get_origin(f.annotation) is list
            yield from bounded_keys(tables[0], f"{path}[0]." if listed else f"{path}.")
            continue
        kind = _scalar(f.annotation)
        if kind is not None:
            for op, bound in _bounds(f.annotation, f):
                yield path, kind, op, bound


def outside(kind: type, op: str, bound: float):
    """A value just outside the bound."""
    if op in ("gt", "lt"):
        return kind(bound)
    if op == "ge":
        return kind(bound - (1 if kind is int else 0.5))
    return kind(bound + 1) if kind is int else kind(bound * 2 + 1)


def scenario_with(path: str, value) -> dict:
    table = path.rpartition(".")[0]
    data = copy.deepcopy(BASE)
    ctx = max((k for k in CONTEXT if table == k or table.startswith(k + ".")), key=len, default="")
    data.update(copy.deepcopy(CONTEXT.get(ctx, {})))
    node = data
    parts = path.replace("[0]", ".0").split(".")
    for part in parts[:-1]:
        node = node[int(part)] if part.isdigit() else node.setdefault(part, {})
    node[parts[-1]] = value
    return data


BOUNDED = list(bounded_keys())


def test_the_schema_walk_finds_the_bounded_keys():
    keys = {p for p, *_ in BOUNDED}
    for key in ("dt", "swarm.count", "formation.d_c", "avoidance.tol", "obstacles[0].radius"):
        assert key in keys
    assert {"events[0].at", "events[0].add.count", "events[0].scatter.radius"} <= keys


@pytest.mark.parametrize(
    ("path", "kind", "op", "bound"), BOUNDED, ids=[f"{p}-{op}" for p, _, op, _ in BOUNDED]
)
def test_every_bounded_key_names_itself_and_its_range(path, kind, op, bound):
    value = outside(kind, op, bound)
    text = message(scenario_with(path, value))
    found = re.match(rf"^{re.escape(path)} = (\S+): must be (a number )?(\S+) (\S+)", text)
    assert found, text
    assert float(found.group(1)) == value
    assert found.group(3) == SYMBOL[op]
    assert float(found.group(4)) == pytest.approx(bound)


def test_a_long_value_is_shortened_to_keep_one_line():
    text = message({"swarm": {"positions": [[0.0, 0.0]] * 500 + [[1.0]]}})
    assert text == "swarm.positions[500] = [1.0]: must have at least 2 items, not 1"
    text = message(with_keys(description=["x" * 500]))
    assert text.startswith("description = [") and len(text) < 120


# -- files ------------------------------------------------------------------------------------

FILES = [
    ("empty.toml", b"", "{p}: the file is empty"),
    ("blank.yaml", b"   \n\n", "{p}: the file is empty"),
    (
        "comment.yaml",
        b"# only a comment\n",
        "{p}: the file has no keys (a scenario needs at least [swarm])",
    ),
    (
        "s.json",
        b'{"swarm": {"count": 3}}',
        "{p}: unknown file type '.json'; allowed: .toml, .yaml, .yml",
    ),
    (
        "noext",
        b"[swarm]\ncount = 3\n",
        "{p}: unknown file type '(none)'; allowed: .toml, .yaml, .yml",
    ),
    (
        "bad.toml",
        b"[swarm]\ncount = = 3\n",
        "{p}: not valid TOML (Invalid value (at line 2, column 9))",
    ),
    (
        "bad.yaml",
        b"swarm: [1, 2\n",
        "{p}: not valid YAML at line 2 (expected ',' or ']', but got '<stream end>')",
    ),
    ("list.yaml", b"- 1\n- 2\n", "{p}: the top level must be a table of keys, not a list"),
    ("value.yaml", b"42\n", "{p}: the top level must be a table of keys, not a single value (42)"),
    ("binary.toml", b"\xff\xfe\x00\x01", "{p}: not UTF-8 text (a binary file?)"),
    (
        "dup.yaml",
        b"swarm:\n  count: 3\nswarm:\n  count: 4\n",
        "{p}: not valid YAML at line 3 (key 'swarm' is given twice (lines 1 and 3))",
    ),
]


@pytest.mark.parametrize(("name", "content", "expected"), FILES, ids=[f[0] for f in FILES])
def test_bad_file_message(tmp_path, name, content, expected):
    p = tmp_path / name
    p.write_bytes(content)
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    assert str(info.value) == expected.format(p=p)


def test_a_directory_or_a_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match=r": is a directory, not a scenario file$"):
        read_file(tmp_path)
    with pytest.raises(ScenarioError, match=r"nope\.toml: no such scenario file$"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper-circl")
    assert "did you mean 'paper-circle'?" in str(info.value)


def test_yaml_and_toml_give_the_same_messages(tmp_path):
    t = tmp_path / "s.toml"
    t.write_text("[swarm]\ncount = 3\nvehicle = 'point'\n[avoidance]\ndistance = -3\n")
    y = tmp_path / "s.yaml"
    y.write_text("swarm: {count: 3, vehicle: point}\navoidance: {distance: -3}\n")
    for p in (t, y):
        with pytest.raises(ScenarioError) as info:
            load_scenario(p)
        assert str(info.value) == 'avoidance.distance = -3: must be a number > 0 or "auto"'


def test_yaml_exponent_without_a_dot_is_a_string_and_says_so(tmp_path):
    # YAML 1.1 (PyYAML) reads 1e-3 as a string; the message tells how to write it.
    y = tmp_path / "s.yaml"
    y.write_text("swarm: {count: 3, vehicle: point}\ndt: 1e-3\nrecord_every: 0.01\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(y)
    assert str(info.value) == (
        'dt = "1e-3": must be a number, not a string; write it as a bare number, e.g. 0.001'
    )


# -- --set overrides --------------------------------------------------------------------------

OVERRIDES = [
    ("formation.d_c", "--set 'formation.d_c': expected KEY=VALUE, e.g. formation.d_c=15"),
    ("=5", "--set '=5': expected KEY=VALUE, e.g. formation.d_c=15"),
    (
        "formation..d_c=1",
        "--set 'formation..d_c=1': KEY 'formation..d_c' must be dotted key names, e.g. "
        "formation.d_c",
    ),
    ("dt=", "--set 'dt=': no value after '='; e.g. dt=15"),
    ("formation.d_c.x=1", "--set 'formation.d_c.x=1': formation.d_c is a value, not a table"),
    (
        "swarm.positions=[[0, 0]",
        "--set 'swarm.positions=[[0, 0]': '[[0, 0]' is not a valid TOML value (list, table or "
        "string)",
    ),
]


@pytest.mark.parametrize(("item", "expected"), OVERRIDES, ids=[o[0] for o in OVERRIDES])
def test_bad_override_message(item, expected):
    with pytest.raises(ScenarioError) as info:
        apply_overrides({"formation": {"d_c": 10.0}}, [item])
    assert str(info.value) == expected


def test_overrides_are_validated_like_the_file():
    with pytest.raises(ScenarioError) as info:
        load_scenario(BASE, overrides=["formaton.d_c=3"])
    assert str(info.value) == "formaton: unknown key; did you mean 'formation'?"
    sc = load_scenario(BASE, overrides=["swarm.vehicle=unicycle", "avoidance.distance=auto"])
    assert sc.swarm.vehicle == "unicycle" and sc.avoidance.distance == "auto"


# -- the command line ---------------------------------------------------------------------------


def _one_line(res) -> str:
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    assert "Traceback" not in res.output
    return lines[0]


def test_cli_bad_key_exit_2_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[swarm]\ncount = 3\n[formation]\nalpah = 2.0\n")
    out = tmp_path / "out"
    res = runner.invoke(app, ["run", str(bad), "--out", str(out)])
    assert res.exit_code == 2
    assert _one_line(res) == "error: formation.alpah: unknown key; did you mean 'alpha'?"
    assert not out.exists()  # checked before any work


def test_cli_keeps_brackets_of_key_paths(tmp_path):
    res = runner.invoke(
        app, ["validate", "paper-circle", "--set", "obstacles=[{center = [0.0, 0.0]}]"]
    )
    assert res.exit_code == 2
    assert _one_line(res) == "error: obstacles[0].radius: required key is missing"


def test_cli_dt_beyond_the_vehicle_exit_2_before_any_work(tmp_path):
    out = tmp_path / "out"
    res = runner.invoke(app, ["run", "paper-circle", "--set", "dt=0.05", "--out", str(out)])
    assert res.exit_code == 2
    assert _one_line(res).startswith("error: dt = 0.05: must be <= 0.0125 s")
    assert not out.exists()


def test_cli_bad_duration_option(tmp_path):
    res = runner.invoke(app, ["run", "--duration", "-1", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert _one_line(res) == "error: duration = -1.0: must be > 0"


def test_cli_bad_out_is_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    res = runner.invoke(app, ["run", "--set", "swarm.count=3", "--out", str(f)])
    assert res.exit_code == 2
    assert _one_line(res) == f"error: --out {f}: exists and is not a directory"


def test_cli_bad_out_under_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    res = runner.invoke(app, ["run", "--set", "swarm.count=3", "--out", str(f / "sub")])
    assert res.exit_code == 2
    assert _one_line(res) == f"error: --out {f / 'sub'}: cannot create it (Not a directory)"


def test_cli_resume_takes_no_scenario_options(tmp_path):
    res = runner.invoke(app, ["run", "--resume", str(tmp_path), "--seed", "3", "--out", "x"])
    assert res.exit_code == 2
    assert _one_line(res) == (
        f"error: --resume takes no --seed, --out: it continues the run in {tmp_path} as is"
    )
    res = runner.invoke(app, ["run", "--resume", str(tmp_path)])
    assert res.exit_code == 2
    assert _one_line(res) == f"error: --resume {tmp_path}: not a swarmfield run (no manifest.json)"


def test_cli_subprocess_no_traceback_and_debug_shows_it(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("swarm: {count: 0}\n")
    cmd = [sys.executable, "-m", "swarmfield"]
    res = subprocess.run([*cmd, "run", str(bad)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stdout == ""
    assert res.stderr.strip() == "error: swarm.count = 0: must be >= 1"
    res = subprocess.run(
        [*cmd, "--debug", "run", str(bad)], capture_output=True, text=True, timeout=120
    )
    assert res.returncode != 0
    assert "Traceback" in res.stderr
    assert "ScenarioError: swarm.count = 0: must be >= 1" in res.stderr
