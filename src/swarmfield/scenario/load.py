"""Loading scenarios: files (TOML or YAML), shipped presets, dicts, and ``KEY=VALUE`` overrides.

Files are data: TOML is read with :mod:`tomllib`, YAML with a ``yaml.SafeLoader`` (that also
rejects duplicate keys); nothing is ever evaluated or unpickled, and a YAML tag such as
``!!python/object`` is refused. Every problem becomes a :class:`ScenarioError` whose message is
one line naming the key path, the value and what is allowed.

Validation is strict at this boundary: a string is not a number (``dt = "0.01"``), a boolean
is not a number (``dt = true``) and a number is not a boolean. After the schema, the checks
that need a built part run here too, so that a scenario that validates also runs: the vehicle
takes every ``[vehicle]`` key given, ``dt`` is within the vehicle's ``max_dt``, and an exact
neighbour sum (``avoidance.tol = 0``) has an algorithm that can do it.

A scenario that is valid but cannot do what it asks is loaded with a
:class:`swarmfield.FeasibilityWarning` (not an error: it may be what the user studies): more
robots than the band holds at the avoidance distance, n × D > the band's perimeter, at the
start or after an event (:func:`feasibility_problems`).
"""

from __future__ import annotations

import math
import re
import tomllib
import warnings
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path as FsPath
from typing import Any

import numpy as np
import yaml
from pydantic import ValidationError

from swarmfield import FeasibilityWarning
from swarmfield.scenario.errors import did_you_mean, format_error, show
from swarmfield.scenario.schema import Scenario


class ScenarioError(ValueError):
    """A scenario (file, preset, dict or override) that cannot be used; one-line message."""


PRESET_PACKAGE = "swarmfield.scenario.presets"
#: Scenario files larger than this are refused before parsing (10⁵ robots need ~4 MB).
MAX_FILE_BYTES = 256 * 1024 * 1024


def preset_names() -> list[str]:
    """Names of the shipped presets."""
    root = resources.files(PRESET_PACKAGE)
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def preset_path(name: str) -> FsPath:
    """Filesystem path of a shipped preset."""
    if name not in preset_names():
        hint = did_you_mean(name, preset_names()).removeprefix(";")
        raise ScenarioError(
            f"{name!r}: neither a scenario file nor a preset;{hint or ' presets:'} "
            f"{'(all: ' if hint else ''}`swarmfield presets`{')' if hint else ''}"
        )
    return FsPath(str(resources.files(PRESET_PACKAGE).joinpath(f"{name}.toml")))


def preset_summary(name: str) -> str:
    """The one-line description of a preset."""
    data = read_file(preset_path(name))
    return (
        str(data.get("description", "")).strip().splitlines()[0] if data.get("description") else ""
    )


# -- parsing files ----------------------------------------------------------------------------


class _SafeUniqueLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` (plain data only) that also refuses a key given twice."""


def _construct_mapping(loader: _SafeUniqueLoader, node: yaml.MappingNode, deep: bool = False):
    loader.flatten_mapping(node)
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, "a key must be a plain value", key_node.start_mark
            ) from None
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None,
                None,
                f"key {key!r} is given twice (lines {seen[key] + 1} and "
                f"{key_node.start_mark.line + 1})",
                key_node.start_mark,
            )
        seen[key] = key_node.start_mark.line
    return loader.construct_mapping(node, deep=deep)


_SafeUniqueLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping
)


def _yaml_error(p: FsPath, exc: yaml.YAMLError) -> ScenarioError:
    mark = getattr(exc, "problem_mark", None)
    where = f" at line {mark.line + 1}" if mark is not None else ""
    problem = str(getattr(exc, "problem", "") or "").strip()
    tag = re.search(r"tag '([^']*)'", problem)
    if isinstance(exc, yaml.constructor.ConstructorError) and tag:
        name = tag.group(1).replace("tag:yaml.org,2002:", "!!")
        return ScenarioError(
            f"{p}: YAML tag {name!r}{where} is not allowed; scenario files hold plain data "
            "(numbers, strings, lists, tables) only"
        )
    detail = f" ({problem})" if problem else ""
    return ScenarioError(f"{p}: not valid YAML{where}{detail}")


def read_file(path: str | FsPath) -> dict[str, Any]:
    """Parse a TOML (``.toml``) or YAML (``.yaml``/``.yml``) file into a dict."""
    p = FsPath(path)
    if p.is_dir():
        raise ScenarioError(f"{p}: is a directory, not a scenario file")
    if not p.is_file():
        raise ScenarioError(f"{p}: no such scenario file")
    suffix = p.suffix.lower()
    if suffix not in (".toml", ".yaml", ".yml"):
        raise ScenarioError(
            f"{p}: unknown file type {suffix or '(none)'!r}; allowed: .toml, .yaml, .yml"
        )
    try:
        if p.stat().st_size > MAX_FILE_BYTES:
            raise ScenarioError(f"{p}: larger than {MAX_FILE_BYTES >> 20} MiB; not a scenario")
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(f"{p}: not UTF-8 text (a binary file?)") from None
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read ({exc.strerror or exc})") from None
    if not text.strip():
        raise ScenarioError(f"{p}: the file is empty")
    if suffix == ".toml":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{p}: not valid TOML ({exc})") from None
    else:
        try:
            data = yaml.load(text, Loader=_SafeUniqueLoader)  # noqa: S506 (a SafeLoader)
        except yaml.YAMLError as exc:
            raise _yaml_error(p, exc) from None
        except RecursionError:
            raise ScenarioError(f"{p}: nested too deeply to be a scenario") from None
    if data is None or data == {}:
        raise ScenarioError(f"{p}: the file has no keys (a scenario needs at least [swarm])")
    if not isinstance(data, dict):
        kind = "a list" if isinstance(data, list) else f"a single value ({show(data)})"
        raise ScenarioError(f"{p}: the top level must be a table of keys, not {kind}")
    return data


# -- overrides --------------------------------------------------------------------------------

_KEY_PART = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def parse_override(item: str) -> tuple[list[str], Any]:
    """``"formation.d_c=15"`` → (["formation", "d_c"], 15). Values are read as TOML values;
    anything that is not a TOML value is taken as a string (``swarm.vehicle=point``)."""
    key, sep, raw = item.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise ScenarioError(f"--set {item!r}: expected KEY=VALUE, e.g. formation.d_c=15")
    parts = key.split(".")
    if not all(_KEY_PART.match(part) for part in parts):
        raise ScenarioError(
            f"--set {item!r}: KEY {key!r} must be dotted key names, e.g. formation.d_c"
        )
    if not raw:
        raise ScenarioError(f"--set {item!r}: no value after '='; e.g. {key}=15")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        if raw[0] in "[{\"'":
            raise ScenarioError(
                f"--set {item!r}: {raw!r} is not a valid TOML value (list, table or string)"
            ) from None
        value = raw
    return parts, value


def apply_overrides(data: Mapping[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """A deep copy of ``data`` with each ``KEY=VALUE`` override applied."""
    out = _deep_copy(data)
    for item in overrides:
        path, value = parse_override(item)
        node: Any = out
        for k, part in enumerate(path[:-1]):
            nxt = node.get(part)
            if nxt is None:
                nxt = node[part] = {}
            if not isinstance(nxt, dict):
                where = ".".join(path[: k + 1])
                raise ScenarioError(f"--set {item!r}: {where} is a value, not a table")
            node = nxt
        node[path[-1]] = value
    return out


def _deep_copy(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {k: _deep_copy(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_deep_copy(v) for v in x]
    return x


# -- loading ----------------------------------------------------------------------------------


def _looks_like_path(name: str) -> bool:
    p = FsPath(name)
    return bool(p.suffix) or "/" in name or "\\" in name or p.exists()


def load_scenario(
    source: str | FsPath | Mapping[str, Any] | Scenario | None = None,
    *,
    overrides: Iterable[str] = (),
) -> Scenario:
    """Load and validate a scenario from a preset name, a file, a dict or a Scenario.

    ``None`` loads ``paper-circle``. Returns a resolved, immutable :class:`Scenario`. Warns
    (:class:`swarmfield.FeasibilityWarning`) when the band cannot hold the swarm at the
    avoidance distance; a Scenario passed in again without overrides is not warned twice.
    """
    overrides = tuple(overrides)
    if isinstance(source, Scenario) and not overrides:
        return validate(source.to_dict())
    if isinstance(source, Scenario):
        data: Mapping[str, Any] = source.to_dict()
    elif isinstance(source, Mapping):
        data = source
    elif source is None or isinstance(source, str | FsPath):
        name = "paper-circle" if source is None else str(source)
        if isinstance(source, FsPath) or _looks_like_path(name):
            data = read_file(name)
        else:
            data = read_file(preset_path(name))
    else:
        raise ScenarioError(
            f"scenario: expected a preset name, a file path, a dict or a Scenario, "
            f"not {type(source).__name__}"
        )
    data = apply_overrides(data, overrides)
    sc = validate(data)
    for problem in feasibility_problems(sc):
        warnings.warn(problem, FeasibilityWarning, stacklevel=2)
    return sc


def feasibility_problems(sc: Scenario) -> list[str]:
    """Why a band cannot hold its robots at the avoidance distance, once per time it happens:
    at the start and after each event. A group's robots share a band with every group of
    the same formation; with n robots on it at a fixed ``avoidance.distance`` D (ft), a ring
    of perimeter P (ft; :func:`swarmfield.fields.formation.band_perimeter`) needs n × D ≤ P,
    a shell of area A (ft²) needs n ≤ A / (√3/2 · D²) (the triangular lattice). D = "auto"
    is feasible by construction; no band (limiting functions off) or no robot avoidance has
    nothing to check.
    """
    from swarmfield.fields.formation import band_area, band_perimeter, ring_radius
    from swarmfield.recovery import timeline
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


def validate(data: Mapping[str, Any]) -> Scenario:
    """Validate a dict against the schema (strictly: no string or boolean taken for a number)
    and the checks that need the vehicle; raise :class:`ScenarioError` with one line."""
    if not isinstance(data, Mapping):
        raise ScenarioError(f"scenario: expected a table of keys, not {type(data).__name__}")
    data = _plain(data)
    try:
        sc = Scenario.model_validate(data, strict=True).resolved()
    except ValidationError as exc:
        raise ScenarioError(format_error(exc, data)) from None
    check_runnable(sc)
    return sc


def _plain(x: Any) -> Any:
    """Plain data: mappings as dicts, tuples as lists, numpy scalars and arrays as Python
    numbers and lists (so that strict validation judges values, not their container types)."""
    if isinstance(x, Mapping):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if type(x).__module__ == "numpy" and hasattr(x, "tolist"):
        return _plain(x.tolist())
    return x


def check_runnable(sc: Scenario) -> None:
    """The checks beyond the schema: ``[vehicle]`` keys, dt against the vehicle's max_dt, and
    the neighbour algorithm for ``avoidance.tol``. Raises :class:`ScenarioError`."""
    from swarmfield.vehicles import make_vehicle, vehicle_parameters

    name = sc.swarm.vehicle
    given = sc.vehicle.model_dump(exclude_none=True)
    allowed = set(vehicle_parameters(name))
    takes = [
        k for k in type(sc.vehicle).model_fields if (k[:-4] if k.endswith("_deg") else k) in allowed
    ]
    for key in given:
        param = key[:-4] if key.endswith("_deg") else key
        if param not in allowed:
            raise ScenarioError(
                f"vehicle.{key} = {show(given[key])}: not a parameter of the {name!r} vehicle "
                f"(swarm.vehicle); {name!r} takes {', '.join(takes) or 'no parameters'}"
            )
    params = {(k[:-4] if k.endswith("_deg") else k): v for k, v in given.items()}
    if "steer_limit" in params:
        params["steer_limit"] = math.radians(params["steer_limit"])
    try:
        vehicle = make_vehicle(name, **params)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"vehicle: {exc}") from None
    max_dt = float(vehicle.max_dt)
    if sc.dt > max_dt:
        raise ScenarioError(
            f"dt = {show(sc.dt)}: must be <= {max_dt:.6g} s, the largest step the "
            f"{name!r} vehicle integrates stably (see its max_dt)"
        )
    a = sc.avoidance
    if a.enabled and a.tol == 0.0 and a.normal != "literal":
        if a.algorithm == "celllist" or (a.algorithm == "auto" and _max_robots(sc) > 256):
            raise ScenarioError(
                f'avoidance.tol = 0: an exact sum needs avoidance.algorithm = "allpairs" '
                f"(got {a.algorithm!r} with up to {_max_robots(sc)} robots); or give tol > 0"
            )


def _max_robots(sc: Scenario) -> int:
    n = sc.swarm.n
    for e in getattr(sc, "events", None) or ():
        add = getattr(e, "add", None)
        n += add.n if add is not None else 0
    return n
