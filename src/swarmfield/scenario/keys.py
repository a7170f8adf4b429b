"""Dotted key paths into a scenario (``formation.d_c``): the machinery behind the ``set``
tables of events and the axes of sweeps, generic over the schema's root table.

A ``set`` table may nest (``{"formation": {"d_c": 15}}``) or use dotted keys
(``{"formation.d_c": 15}``): :func:`flatten_updates` makes them one form. :func:`key_walk`
follows a path through the pydantic tables of the schema (:mod:`.schema` passes its
:class:`~swarmfield.scenario.schema.Scenario`), :func:`nearest_key` finds the key a
mistyped part most likely meant, :func:`set_key_problem` says why a path cannot be set, and
:func:`assign_paths` writes values at paths of a scenario dict.
"""

from __future__ import annotations

import copy
import difflib
from typing import Any

from pydantic import BaseModel


def flatten_updates(updates: Any, prefix: str = "") -> dict[str, Any]:
    """``{"formation": {"d_c": 15}}`` and ``{"formation.d_c": 15}`` → ``{"formation.d_c": 15}``."""
    out: dict[str, Any] = {}
    for key, value in dict(updates).items():
        path = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out.update(flatten_updates(value, path + "."))
        else:
            out[path] = value
    return out


def table_model(annotation: Any) -> type[BaseModel] | None:
    """The schema table of a field (``X`` or ``X | None``), None for a value or a list."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    if getattr(annotation, "__origin__", None) is list:
        return None
    for arg in getattr(annotation, "__args__", ()) or ():
        if isinstance(arg, type) and issubclass(arg, BaseModel):
            return arg
    return None


def key_walk(
    root: type[BaseModel], parts: list[str]
) -> tuple[int, str | None, type[BaseModel] | None]:
    """Follow the dotted key path ``parts`` through the schema from its table ``root``.

    Returns (depth, problem, model): ``problem`` None when every part names a key (``model``
    the table the path ends at, None for a value); ``"value"`` when ``parts[depth]`` follows a
    value; ``"unknown"`` when ``parts[depth]`` is not a key of ``model``, the table there.
    """
    model: type[BaseModel] | None = root
    for depth, part in enumerate(parts):
        if model is None:
            return depth, "value", None
        if part not in model.model_fields:
            return depth, "unknown", model
        model = table_model(model.model_fields[part].annotation)
    return len(parts), None, model


def nearest_key(parts: list[str], depth: int, model: type[BaseModel]) -> str | None:
    """The key path ``parts`` with its part ``depth``, which ``model`` (the table there) has
    no key for, replaced by the nearest of its keys (difflib), or None when none is near."""
    close = difflib.get_close_matches(parts[depth], list(model.model_fields), n=1, cutoff=0.6)
    return ".".join([*parts[:depth], close[0]]) if close else None


def set_key_problem(root: type[BaseModel], settable: tuple[str, ...], key: str) -> str | None:
    """Why ``key`` (a dotted path such as ``formation.d_c``) cannot be set in a scenario of
    table ``root`` whose top-level tables ``settable`` may change, or None."""
    parts = key.split(".")
    if parts[0] not in settable:
        if parts[0] in root.model_fields:
            return f"{parts[0]!r} cannot change during a run; settable: {', '.join(settable)}"
        close = difflib.get_close_matches(parts[0], settable, n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else f"; settable: {', '.join(settable)}"
        return f"unknown key {key!r}{hint}"
    depth, problem, model = key_walk(root, parts)
    where = ".".join(parts[:depth])
    if problem == "value":
        return f"unknown key {key!r}: {where} is a value, not a table"
    if problem == "unknown":
        hint = nearest_key(parts, depth, model)
        if hint is not None:
            return f"unknown key {key!r}; did you mean {hint!r}?"
        return f"unknown key {key!r}; {where} has: {', '.join(model.model_fields)}"
    return None


def apply_updates(data: dict[str, Any], updates: Any) -> dict[str, Any]:
    """A copy of the scenario dict ``data`` with each ``set`` key path assigned its value."""
    return assign_paths(data, flatten_updates(updates))


def assign_paths(data: Any, updates: Any) -> dict[str, Any]:
    """A deep copy of scenario ``data`` with each dotted key path of ``updates`` set to its
    value (a value that is a table replaces the table)."""
    out = copy.deepcopy(dict(data))
    for key, value in dict(updates).items():
        node = out
        parts = key.split(".")
        for part in parts[:-1]:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        node[parts[-1]] = copy.deepcopy(value)
    return out


__all__ = [
    "apply_updates",
    "assign_paths",
    "flatten_updates",
    "key_walk",
    "nearest_key",
    "set_key_problem",
    "table_model",
]
