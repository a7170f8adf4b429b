"""Loading scenarios: files (TOML or YAML), shipped presets, dicts, and ``KEY=VALUE`` overrides.

Files are data: TOML is read with :mod:`tomllib`, YAML with ``yaml.safe_load``; nothing is ever
evaluated or unpickled. Every problem becomes a :class:`ScenarioError` whose message is one line
naming the key path, the value and what is allowed.
"""

from __future__ import annotations

import difflib
import tomllib
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path as FsPath
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from swarmfield.scenario.schema import Scenario


class ScenarioError(ValueError):
    """A scenario (file, preset, dict or override) that cannot be used; one-line message."""


PRESET_PACKAGE = "swarmfield.scenario.presets"


def preset_names() -> list[str]:
    """Names of the shipped presets."""
    root = resources.files(PRESET_PACKAGE)
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def preset_path(name: str) -> FsPath:
    """Filesystem path of a shipped preset."""
    if name not in preset_names():
        hint = _did_you_mean(name, preset_names())
        raise ScenarioError(f"unknown preset {name!r}{hint}; see `swarmfield presets`")
    return FsPath(str(resources.files(PRESET_PACKAGE).joinpath(f"{name}.toml")))


def preset_summary(name: str) -> str:
    """The one-line description of a preset."""
    data = read_file(preset_path(name))
    return (
        str(data.get("description", "")).strip().splitlines()[0] if data.get("description") else ""
    )


def read_file(path: str | FsPath) -> dict[str, Any]:
    """Parse a TOML (``.toml``) or YAML (``.yaml``/``.yml``) file into a dict."""
    p = FsPath(path)
    if not p.is_file():
        raise ScenarioError(f"{p}: no such scenario file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{p}: cannot read as UTF-8 text ({exc.__class__.__name__})") from exc
    if not text.strip():
        raise ScenarioError(f"{p}: the file is empty")
    suffix = p.suffix.lower()
    if suffix in (".yaml", ".yml"):
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" at line {mark.line + 1}" if mark is not None else ""
            raise ScenarioError(f"{p}: not valid YAML{where}") from exc
    elif suffix == ".toml":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(f"{p}: not valid TOML ({exc})") from exc
    else:
        raise ScenarioError(f"{p}: unknown file type {suffix!r}; allowed: .toml, .yaml, .yml")
    if not isinstance(data, dict):
        raise ScenarioError(
            f"{p}: the top level must be a table of keys, not {type(data).__name__}"
        )
    return data


def parse_override(item: str) -> tuple[list[str], Any]:
    """``"formation.d_c=15"`` → (["formation", "d_c"], 15). Values are read as TOML values;
    anything that is not a TOML value is taken as a string (``swarm.vehicle=point``)."""
    key, sep, raw = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError(f"--set {item!r}: expected KEY=VALUE, e.g. formation.d_c=15")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return key.split("."), value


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
                raise ScenarioError(f"--set {item!r}: {where} is not a table")
            node = nxt
        node[path[-1]] = value
    return out


def _deep_copy(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {k: _deep_copy(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_deep_copy(v) for v in x]
    return x


def load_scenario(
    source: str | FsPath | Mapping[str, Any] | Scenario | None = None,
    *,
    overrides: Iterable[str] = (),
) -> Scenario:
    """Load and validate a scenario from a preset name, a file, a dict or a Scenario.

    ``None`` loads ``paper-circle``. Returns a resolved, immutable :class:`Scenario`.
    """
    if isinstance(source, Scenario):
        data: Mapping[str, Any] = source.to_dict()
    elif isinstance(source, Mapping):
        data = source
    else:
        name = "paper-circle" if source is None else str(source)
        p = FsPath(name)
        if p.suffix.lower() in (".toml", ".yaml", ".yml") or p.exists():
            data = read_file(p)
        else:
            data = read_file(preset_path(name))
    data = apply_overrides(data, overrides)
    return validate(data)


def validate(data: Mapping[str, Any]) -> Scenario:
    """Validate a dict against the schema; raise :class:`ScenarioError` with one line."""
    try:
        return Scenario.model_validate(dict(data)).resolved()
    except ValidationError as exc:
        raise ScenarioError(format_error(exc, data)) from None


# -- error messages ---------------------------------------------------------------------------


def _did_you_mean(word: str, options: Iterable[str]) -> str:
    close = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _model_at(loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The schema model that owns the key at ``loc`` (skipping list indices)."""
    model: Any = Scenario
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        model = _unwrap_model(field.annotation)
        if model is None:
            return None
    return model


def _unwrap_model(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or ():
        found = _unwrap_model(arg)
        if found is not None:
            return found
    return None


def _value_at(data: Any, loc: tuple[Any, ...]) -> Any:
    node = data
    for part in loc:
        try:
            node = node[part]
        except (KeyError, IndexError, TypeError):
            return None
    return node


_RANGE = {
    "greater_than": "> {gt}",
    "greater_than_equal": ">= {ge}",
    "less_than": "< {lt}",
    "less_than_equal": "<= {le}",
}


def format_error(exc: ValidationError, data: Any) -> str:
    """One line for the first error of a pydantic ValidationError."""
    errs = exc.errors(include_url=False)
    # Prefer the most specific error: unknown keys and ranges before union noise.
    errs.sort(key=lambda e: 0 if e["type"] == "extra_forbidden" else 1)
    e = errs[0]
    loc = tuple(
        p for p in e["loc"] if not (isinstance(p, str) and ("[" in p or p.startswith("function-")))
    )
    # Drop union-branch tags such as 'float' or 'literal['auto']' pydantic inserts in loc.
    loc = tuple(
        p for p in loc if not (isinstance(p, str) and (p in _BRANCH or p.startswith("literal")))
    )
    key = ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in loc).replace(".[", "[")
    value = _value_at(data, loc)
    kind = e["type"]
    more = (
        f" (and {len(errs) - 1} more problem{'s' if len(errs) > 2 else ''})"
        if len(errs) > 1
        else ""
    )
    if kind == "extra_forbidden":
        model = _model_at(loc)
        options = list(model.model_fields) if model else []
        hint = _did_you_mean(str(loc[-1]), options)
        allowed = f"; allowed keys: {', '.join(options)}" if not hint and options else ""
        return f"{key}: unknown key{hint}{allowed}{more}"
    if kind == "missing":
        return f"{key}: required key is missing{more}"
    if kind in _RANGE:
        rng = _RANGE[kind].format(**e.get("ctx", {}))
        return f"{key} = {value!r}: must be {rng}{more}"
    if kind == "literal_error":
        return f"{key} = {value!r}: allowed values are {e['ctx']['expected']}{more}"
    if kind in ("too_short", "too_long"):
        return f"{key} = {value!r}: {e['msg'].lower()}{more}"
    if kind == "value_error":
        msg = str(e["msg"]).removeprefix("Value error, ")
        return f"{msg}{more}" if not key else f"{key}: {msg}{more}"
    if kind == "finite_number":
        return f"{key} = {value!r}: must be a finite number{more}"
    return f"{key} = {value!r}: {e['msg']}{more}" if key else f"{e['msg']}{more}"


_BRANCH = {
    "float",
    "int",
    "str",
    "bool",
    "list[float]",
    "Spawn",
    "constrained-float",
    "constrained-int",
    "none",
}
