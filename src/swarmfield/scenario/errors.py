"""One-line messages for scenario problems: the key path, the value, what is allowed.

:class:`ScenarioError` is every such problem (:class:`EventError`: an event that cannot be
applied when it is due).

:func:`format_error` turns a pydantic ``ValidationError`` into one line, with a "did you mean"
for unknown keys and values (:func:`did_you_mean`) and values shown short (:func:`show`).
"""

from __future__ import annotations

import difflib
import json
import re
from collections.abc import Iterable, Mapping
from typing import Any

from pydantic import BaseModel, ValidationError

from swarmfield.scenario.schema import Scenario


class ScenarioError(ValueError):
    """A scenario (file, preset, dict or override) that cannot be used; one-line message."""


class EventError(ScenarioError):
    """An event that cannot be applied now (unknown robot, bad key, …); one-line message."""


def did_you_mean(word: str, options: Iterable[str]) -> str:
    close = difflib.get_close_matches(str(word), [str(o) for o in options], n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _unwrap_model(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or ():
        found = _unwrap_model(arg)
        if found is not None:
            return found
    return None


def _model_at(loc: tuple[Any, ...], root: type[BaseModel] = Scenario) -> type[BaseModel] | None:
    """The schema model that owns the key at ``loc`` (skipping list indices)."""
    model: Any = root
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


_MISSING = object()


def _value_at(data: Any, loc: tuple[Any, ...]) -> Any:
    node = data
    for part in loc:
        try:
            node = node[part]
        except (KeyError, IndexError, TypeError):
            return _MISSING
    return node


def show(value: Any, limit: int = 60) -> str:
    """A value as the scenario file writes it (TOML-ish), shortened to ``limit`` characters."""

    def show(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if v is None:
            return "null"
        if isinstance(v, str):
            return json.dumps(v, ensure_ascii=False)
        if isinstance(v, float):  # shortest exact form: 0.01, 1e+13 (not 10000000000000.0)
            short = f"{v:g}"
            return short if len(repr(v)) > 12 and float(short) == v else repr(v)
        if isinstance(v, int):
            return repr(v)
        if isinstance(v, Mapping):
            return "{" + ", ".join(f"{k} = {show(x)}" for k, x in v.items()) + "}"
        if isinstance(v, list | tuple):
            return "[" + ", ".join(show(x) for x in v) + "]"
        return repr(v)

    text = show(value).replace("\n", " ")
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _num(x: Any) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


_RANGE = {
    "greater_than": ("gt", ">"),
    "greater_than_equal": ("ge", ">="),
    "less_than": ("lt", "<"),
    "less_than_equal": ("le", "<="),
}
_KINDS = {
    "float_type": "a number",
    "float_parsing": "a number",
    "int_type": "an integer",
    "int_parsing": "an integer",
    "int_from_float": "an integer",
    "bool_type": "true or false",
    "bool_parsing": "true or false",
    "string_type": "a string",
    "list_type": "a list",
    "tuple_type": "a list",
    "dict_type": "a table",
    "model_type": "a table",
    "model_attributes_type": "a table",
    "finite_number": "a finite number",
    "none_required": "left out",
}


def _is_tag(part: Any) -> bool:
    """A union-branch or validator tag pydantic inserts in ``loc`` (never a schema key)."""
    if not isinstance(part, str):
        return False
    return (
        "[" in part
        or "-" in part
        or part[:1].isupper()
        or part in {"float", "int", "str", "bool", "none", "list", "dict", "tuple"}
    )


def _clean_loc(e: dict[str, Any]) -> tuple[Any, ...]:
    loc = tuple(e["loc"])
    keep_last = e["type"] in ("extra_forbidden", "missing") and loc
    body = loc[:-1] if keep_last else loc
    cleaned = tuple(p for p in body if not _is_tag(p))
    return cleaned + ((loc[-1],) if keep_last else ())


def _key(loc: tuple[Any, ...]) -> str:
    return ".".join(f"[{p}]" if isinstance(p, int) else str(p) for p in loc).replace(".[", "[")


def _allowed(e: dict[str, Any], union: bool) -> str:
    """What one error says is allowed, as a phrase that completes "must be …"."""
    kind, ctx = e["type"], e.get("ctx") or {}
    if kind in _RANGE:
        name, op = _RANGE[kind]
        return f"{'a number ' if union else ''}{op} {_num(ctx.get(name))}"
    if kind == "literal_error":
        options = re.findall(r"'([^']*)'", str(ctx.get("expected", "")))
        quoted = ", ".join(json.dumps(o) for o in options)
        return f"{'one of ' if len(options) > 1 else ''}{quoted}" if options else "allowed"
    if kind in _KINDS:
        return _KINDS[kind]
    return str(e["msg"]).lower()


def format_error(exc: ValidationError, data: Any, *, root: type[BaseModel] = Scenario) -> str:
    """One line for a pydantic ValidationError: the first problem, and how many more.

    Errors are grouped by key path (pydantic reports one error per union branch, e.g. for
    ``avoidance.distance``: "> 0" and "'auto'"); a group becomes one phrase ("must be a number
    > 0 or \"auto\""). Unknown keys come first, with a "did you mean" when one is close.
    """
    errs = exc.errors(include_url=False)
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for e in errs:
        groups.setdefault(_clean_loc(e), []).append(e)
    locs = list(groups)
    loc = min(
        locs,
        key=lambda lc: (
            0 if any(e["type"] == "extra_forbidden" for e in groups[lc]) else 1,
            locs.index(lc),
        ),  # fmt: skip
    )
    n_more = len(locs) - 1
    more = f" (and {n_more} more problem{'s' if n_more > 1 else ''})" if n_more else ""
    return _message(loc, groups[loc], data, root) + more


def _message(
    loc: tuple[Any, ...], group: list[dict[str, Any]], data: Any, root: type[BaseModel]
) -> str:
    key = _key(loc)
    value = _value_at(data, loc)
    shown = "" if value is _MISSING else f" = {show(value)}"
    kinds = {e["type"] for e in group}
    e = group[0]
    if "extra_forbidden" in kinds:
        model = _model_at(loc, root)
        options = list(model.model_fields) if model else []
        hint = did_you_mean(str(loc[-1]), options)
        allowed = f"; allowed keys: {', '.join(options)}" if not hint and options else ""
        return f"{key}: unknown key{hint}{allowed}"
    if kinds == {"missing"}:
        return f"{key}: required key is missing"
    if e["type"] in ("value_error", "assertion_error") and len(group) == 1:
        msg = str(e["msg"]).removeprefix("Value error, ").removeprefix("Assertion failed, ")
        if not key or msg.startswith((key + " ", key + ".", key + "[", key + ":")):
            return msg
        return f"{key}: {msg}"
    if e["type"] == "string_pattern_mismatch" and loc == ("name",):
        return (
            f"name{shown}: must be 1 to 100 letters, digits, '_', '.' or '-', not starting "
            "with '.' (the name labels files; it is never a path)"
        )
    if e["type"] == "string_pattern_mismatch":
        return f"{key}{shown}: must match {e.get('ctx', {}).get('pattern')}"
    if e["type"] in ("too_short", "too_long") and len(group) == 1:
        ctx = e.get("ctx") or {}
        if e["type"] == "too_short":
            need = f"at least {ctx.get('min_length')}"
        else:
            need = f"at most {ctx.get('max_length')}"
        unit = "characters" if isinstance(value, str) else "items"
        return f"{key}{shown}: must have {need} {unit}, not {ctx.get('actual_length')}"
    union = len(group) > 1
    phrases: list[str] = []
    for err in group:
        phrase = _allowed(err, union)
        if phrase not in phrases:
            phrases.append(phrase)
    text = f"{key}{shown}: must be {' or '.join(phrases)}"
    if isinstance(value, str):
        options = [
            o
            for err in group
            if err["type"] == "literal_error"
            for o in re.findall(r"'([^']*)'", str((err.get("ctx") or {}).get("expected", "")))
        ]
        hint = did_you_mean(value, options) if options else ""
        if hint:
            return text + hint
        if kinds & {"float_type", "int_type", "float_parsing", "int_parsing"}:
            try:
                number = float(value)
            except ValueError:
                pass
            else:
                return f"{text}, not a string; write it as a bare number, e.g. {number!r}"
    return text
