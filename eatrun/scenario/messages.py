"""Validation errors as users read them: every pydantic error of a scenario mapped back to its
key, ``file:line:col``, what is wrong and what is allowed (:class:`~eatrun.errors.ScenarioError`),
and the collection of every error of a file (:class:`Collector`, up to :data:`MAX_ERRORS`).
"""

from __future__ import annotations

import difflib
import types
import typing
from collections.abc import Callable
from typing import Any

from pydantic import ValidationError

from eatrun.errors import ScenarioError, ScenarioErrors
from eatrun.scenario.sections import scenario_model_for
from eatrun.scenario.yamlio import Locations

MAX_ERRORS = 20
"""Most errors reported for one file; more are counted in a last line."""


class Collector:
    """Gathers the errors of one scenario, so that a file's mistakes are reported at once.

    :meth:`check` runs a check and keeps the error it raises (a :class:`ScenarioErrors` gives
    all of its own); :meth:`raise_if_any` raises them together (sorted by position in the file,
    ``--set`` overrides last), the same key reported once.
    """

    def __init__(self) -> None:
        self.errors: list[ScenarioError] = []

    def add(self, error: ScenarioError) -> None:
        self.errors.extend(error.errors if isinstance(error, ScenarioErrors) else [error])

    def check(self, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)``; a ScenarioError it raises is kept (and None returned)."""
        try:
            return fn(*args)
        except ScenarioError as exc:
            self.add(exc)
            return None

    def has_key(self, key: str) -> bool:
        return any(e.key == key for e in self.errors)

    def raise_if_any(self, also: ScenarioError | None = None) -> None:
        if also is not None:
            self.add(also)
        if not self.errors:
            return
        seen: set[tuple[str | None, str]] = set()
        unique = []
        for e in self.errors:
            if (e.key, e.message) in seen or (e.key is not None and any(u.key == e.key for u in unique)):
                continue
            seen.add((e.key, e.message))
            unique.append(e)
        unique.sort(key=_position)
        raise ScenarioErrors(unique[:MAX_ERRORS], more=max(len(unique) - MAX_ERRORS, 0))


def _position(e: ScenarioError) -> tuple[int, int, int]:
    if e.line is None:
        return (1 if e.file == "<--set>" else 0, 10**9, 0)  # a whole-file error first; overrides last
    return (0, e.line, e.col or 0)


def _walk_model(model: Any, data: Any, loc: tuple[Any, ...]) -> tuple[tuple[Any, ...], Any]:
    """Strip pydantic's union-tag entries from ``loc`` and find the model owning its last key."""
    clean: list[Any] = []
    cur_data = data
    cur_model = model
    values: list[Any] = []  # the models of a mapping's values (perturbations.custom), for its next key
    for part in loc:
        if isinstance(cur_data, dict) and part not in cur_data and cur_data.get("type") == part:
            continue  # a discriminated-union tag
        if isinstance(part, str) and (not isinstance(cur_data, (dict, list)) or isinstance(cur_data, list)
                                      or (cur_model is None and not values and part not in cur_data)):
            continue  # a plain union's member name ('float', 'dict[str,float]'): no key of the data
        clean.append(part)
        next_model = None
        sub = cur_data.get(part) if isinstance(cur_data, dict) else None
        if values:
            next_model = _member(values, sub)
            values = []
        elif cur_model is not None and hasattr(cur_model, "model_fields") and part in cur_model.model_fields:
            ann = cur_model.model_fields[part].annotation
            if typing.get_origin(ann) is dict:
                values = _models_in(typing.get_args(ann)[1])
            else:
                next_model = _member(_models_in(ann), sub)
        cur_model = next_model
        cur_data = cur_data.get(part) if isinstance(cur_data, dict) else (
            cur_data[part] if isinstance(cur_data, list) and isinstance(part, int) and part < len(cur_data)
            else None)
    return tuple(clean), cur_model


def _models_in(ann: Any) -> list[Any]:
    """The pydantic models of an annotation: itself, or the members of its (Annotated) union."""
    if typing.get_origin(ann) is typing.Annotated:
        ann = typing.get_args(ann)[0]
    return [a for a in getattr(ann, "__args__", (ann,)) if hasattr(a, "model_fields")]


def _member(cands: list[Any], sub: Any) -> Any:
    """The model of ``cands`` whose ``type`` literal is the data's ``type`` (the first without one,
    or the first of all), or None."""
    chosen = None
    for c in cands:
        lit = c.model_fields.get("type")
        if lit is None or (isinstance(sub, dict) and sub.get("type") == lit.default):
            chosen = c
    return chosen if chosen is not None or not cands else cands[0]


def _reported(exc: ValidationError) -> list[Any]:
    """The errors to report, in pydantic's order: each error, except that of the errors about the
    members of one plain union (the ``float`` and the ``dict`` of ``float | dict``) only the
    deepest is kept, which is usually the member the input was meant for (``{T_d: x}``: the
    mapping's entry, not "not a number")."""
    out: list[Any] = []
    groups: dict[tuple[Any, ...], int] = {}
    for err in exc.errors():
        loc = tuple(err["loc"])
        tags = [i for i, part in enumerate(loc) if isinstance(part, str) and ("[" in part or part in _UNION_MEMBERS)]
        if not tags:
            out.append(err)
            continue
        prefix = loc[: tags[0]]
        if prefix not in groups:
            groups[prefix] = len(out)
            out.append(err)
        elif len(loc) > len(tuple(out[groups[prefix]]["loc"])):
            out[groups[prefix]] = err
    return out


_UNION_MEMBERS = {"float", "int", "str", "bool", "none"}


def pydantic_errors(exc: ValidationError, data: dict[str, Any], locs: Locations) -> list[ScenarioError]:
    """Every error of ``exc`` (the validation of ``data``, located by ``locs``) as a ScenarioError."""
    return [_pydantic_error(err, data, locs) for err in _reported(exc)]


def _pydantic_error(err: Any, data: dict[str, Any], locs: Locations) -> ScenarioError:
    path, owner = _walk_model(scenario_model_for(data), data, tuple(err["loc"]))
    ctx = err.get("ctx") or {}
    kind = err["type"]
    allowed = None
    message = err["msg"]
    if kind == "extra_forbidden":
        _, owner = _walk_model(scenario_model_for(data), data, tuple(err["loc"])[:-1])
        keys = [k for k in (owner.model_fields if owner is not None else {})]
        close = difflib.get_close_matches(str(path[-1]), keys, n=1)
        message = "unknown key" + (f" (did you mean '{close[0]}'?)" if close else "")
        allowed = "keys here: " + ", ".join(keys) if keys else None
    elif kind == "missing" and path and isinstance(path[-1], int):
        path = path[:-1]
        message = "has too few elements"
        allowed = list_shape(data, path)
    elif kind == "missing":
        message = "required key is missing"
    elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        bound = f"{next(iter(ctx.values())):g}"
        message = f"{_show(err['input'])} is out of range"
        allowed = f"a number {op} {bound}"
    elif kind == "finite_number":
        message = "must be a finite number (not NaN or inf)"
        allowed = "a finite number"
    elif kind in ("float_parsing", "float_type", "int_parsing", "int_type", "int_from_float"):
        message = f"{_show(err['input'])} is not a {'whole ' if 'int' in kind else ''}number"
        allowed = "an integer" if "int" in kind else "a number"
    elif kind == "literal_error":
        message = f"{_show(err['input'])} is not allowed"
        allowed = "one of: " + str(ctx.get("expected", "")).replace("'", "").replace(" or ", ", ")
    elif kind in ("bool_parsing", "bool_type"):
        message = f"{_show(err['input'])} is not true or false"
        allowed = "true or false"
    elif kind == "value_error":
        message = str(ctx.get("error", message))
    elif kind == "string_pattern_mismatch":
        message = f"{_show(err['input'])} is not a valid name"
        allowed = "letters, digits, '_', '-', '.' (starting with a letter or digit)"
    elif kind in ("tuple_type", "too_short", "too_long", "list_type"):
        message = f"{_show(err['input'])} has the wrong shape"
        allowed = list_shape(data, path)
    elif kind in ("dict_type", "model_type", "model_attributes_type"):
        message = f"must be a mapping, not {_json_kind(err['input'])}"
    elif kind in ("string_type", "string_sub_type"):
        message = f"{_show(err['input'])} is not text"
        allowed = "a string (quote it: \"...\")"
    elif kind == "none_required":
        message = f"{_show(err['input'])} is not allowed"
        allowed = "null"
    return locs.error(path, message, allowed)


def _show(value: Any) -> str:
    """A loaded value as in messages: Python's repr, but YAML's ``true``, ``false`` and ``null``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return "null" if value is None else repr(value)


def _json_kind(value: Any) -> str:
    """The YAML kind of a loaded value, for messages."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "text"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return "null" if value is None else type(value).__name__


def list_shape(data: dict[str, Any], path: tuple[Any, ...]) -> str:
    """What a list at ``path`` must look like, from its annotation: ``a list of 4 numbers``,
    ``a list of two numbers``, ``a list of two numbers [lo, hi]`` (limits), ``a list of [x, y]
    pairs (at least 2)``."""
    if not path:
        return "a list"
    key = path[-1]
    if "limits" in path and isinstance(key, str):
        return "a list of two numbers [lo, hi]"
    element = isinstance(key, int) and len(path) > 1  # an item of a list of points
    if element:
        path, key = path[:-1], path[-2]
    _, owner = _walk_model(scenario_model_for(data), data, path[:-1])
    field = owner.model_fields.get(key) if owner is not None and isinstance(key, str) else None
    ann = field.annotation if field is not None else None
    if element:
        for arg in (typing.get_args(ann) if typing.get_origin(ann) in (typing.Union, types.UnionType) else (ann,)):
            args = typing.get_args(arg)
            if typing.get_origin(arg) is tuple and len(args) == 2 and args[1] is Ellipsis:
                n = len(typing.get_args(args[0]))
                return "a point [x, y] (a list of two numbers)" if n == 2 else f"a list of {n} numbers"
        return "a list of the right length"
    union = typing.get_origin(ann) in (typing.Union, types.UnionType)
    lengths: list[int] = []
    for arg in (typing.get_args(ann) if union else (ann,)):  # X | None: the X
        if typing.get_origin(arg) is tuple:
            args = typing.get_args(arg)
            if len(args) == 2 and args[1] is Ellipsis:
                inner = typing.get_args(args[0])
                if typing.get_origin(args[0]) is tuple and len(inner) == 2:
                    return "a list of [x, y] pairs (at least 2)"
                return "a list of numbers"
            lengths.append(len(args))
    if len(lengths) > 1:  # a planar or a 3D vector (a line's start): "a list of 2 or 3 numbers"
        return "a list of " + " or ".join(str(n) for n in lengths) + " numbers"
    if lengths:
        return "a list of two numbers" if lengths[0] == 2 else f"a list of {lengths[0]} numbers"
    return "a list of the right length"


__all__ = ["MAX_ERRORS", "Collector", "list_shape", "pydantic_errors"]
