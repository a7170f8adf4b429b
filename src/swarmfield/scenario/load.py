"""Loading scenarios: files (TOML or YAML), shipped presets, dicts, and ``KEY=VALUE`` overrides.

Files are data: TOML is read with :mod:`tomllib`, YAML with a ``yaml.SafeLoader`` (that also
rejects duplicate keys); nothing is ever evaluated or unpickled, and a YAML tag such as
``!!python/object`` is refused. Every problem becomes a :class:`ScenarioError` whose message is
one line naming the key path, the value and what is allowed.

Every scenario loaded is validated (:mod:`swarmfield.scenario.validate`: strictly, then the
checks that need a built part, so that a scenario that validates also runs). A scenario that
is valid but cannot do what it asks is loaded with a :class:`swarmfield.FeasibilityWarning`
(:mod:`swarmfield.scenario.feasibility`).
"""

from __future__ import annotations

import re
import tomllib
import warnings
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path as FsPath
from typing import Any

import yaml

from swarmfield.scenario.errors import ScenarioError, did_you_mean, show
from swarmfield.scenario.feasibility import FeasibilityWarning, feasibility_problems
from swarmfield.scenario.schema import Scenario
from swarmfield.scenario.validate import check_runnable, validate

__all__ = [
    "ScenarioError",
    "apply_overrides",
    "check_runnable",
    "feasibility_problems",
    "load_scenario",
    "parse_override",
    "preset_names",
    "preset_path",
    "preset_summary",
    "read_file",
    "validate",
]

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
