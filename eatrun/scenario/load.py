"""Loading scenarios: YAML data -> defaults merged -> pydantic sections -> cross-section and
closed-loop checks, every error mapped back to ``file:line:col`` (:class:`ScenarioError`).
"""

from __future__ import annotations

import difflib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

from pydantic import ValidationError

from eatrun.engine.simulate import SOLVERS
from eatrun.errors import ScenarioError
from eatrun.model.paths import PATHS
from eatrun.model.plants import PLANTS
from eatrun.model.tracking import METHODS
from eatrun.scenario.sections import GENERIC_DEFAULTS, TOP_KEYS, LoadedScenario, Scenario, _copy, deep_merge
from eatrun.scenario.yamlio import Locations, apply_overrides, load_yaml_text, parse_override, read_scenario_text
from eatrun.util.inputs import InputFile, InputReader, provided_from, resolve_paths
from eatrun.util.registry import UnknownNameError


def _err(locs: Locations, path: tuple[Any, ...], message: str, allowed: str | None = None) -> ScenarioError:
    return locs.error(path, message, allowed)


def _section_type(data: dict[str, Any], section: str) -> Any:
    sec = data.get(section)
    return sec.get("type") if isinstance(sec, dict) else None


def _check_name(locs: Locations, path: tuple[str, ...], name: Any, allowed: list[str], kind: str) -> None:
    if name not in allowed:
        exc = UnknownNameError(kind, name, allowed)
        raise _err(locs, path, exc.message, exc.allowed_text)


def resolve(data: Any, locs: Locations, reader: InputReader | None = None, base_dir: str | None = None) -> Scenario:
    """Fill defaults, check names and validate. Raises ScenarioError.

    Parameters
    ----------
    data, locs
        The loaded (and overridden) data and its locations.
    reader
        Reads the files the scenario names (and remembers them); default: a fresh one (disk).
    base_dir
        The folder relative file names from the text are taken from (None: the current directory).
    """
    if data is None:
        raise _err(locs, (), "the scenario is empty", "a mapping with at least 'name' and 'plant'")
    if not isinstance(data, dict):
        raise _err(locs, (), f"the scenario must be a mapping, not a {type(data).__name__}",
                   "a mapping with at least 'name' and 'plant'")
    for key in data:
        if key not in TOP_KEYS:
            close = difflib.get_close_matches(str(key), TOP_KEYS, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise _err(locs, (key,), f"unknown key{hint}", "top-level keys: " + ", ".join(TOP_KEYS))
    for sec in ("plant", "controller", "path", "tracking", "initial", "perturbations", "simulation",
                "metrics", "outputs"):
        if sec in data and not isinstance(data[sec], dict):
            raise _err(locs, (sec,), f"must be a mapping, not {_json_kind(data[sec])}",
                       f"a mapping of {sec} settings")
    if "name" not in data:
        raise _err(locs, (), "required key 'name' is missing", "a scenario name")
    if "plant" not in data or "type" not in data["plant"]:
        raise _err(locs, ("plant",), "required key 'plant.type' is missing", "one of: " + ", ".join(PLANTS))
    plant_type = data["plant"]["type"]
    _check_name(locs, ("plant", "type"), plant_type, PLANTS.names(), "plant type")
    spec = PLANTS.get(plant_type)
    defaults = deep_merge(GENERIC_DEFAULTS, spec.defaults)
    defaults["plant"] = {"type": plant_type}
    for sec in ("controller", "path"):
        user_type = _section_type(data, sec)
        if user_type is not None and user_type != defaults[sec]["type"]:
            defaults[sec] = {"type": user_type}
    controllers = list(spec.controllers)
    merged = deep_merge(defaults, data)
    _check_name(locs, ("controller", "type"), merged["controller"]["type"], controllers,
                f"controller type (plant '{plant_type}')")
    _check_name(locs, ("path", "type"), merged["path"]["type"], PATHS.names(), "path type")
    method = merged["tracking"].get("method")
    _check_name(locs, ("tracking", "method"), method, METHODS.names(), "tracking method")
    solver = merged["simulation"].get("solver", "LSODA")
    _check_name(locs, ("simulation", "solver"), solver, list(SOLVERS), "solver")
    resolve_paths(merged, locs, base_dir)
    try:
        # strict, in JSON mode: a YAML number, string, boolean, list or mapping is taken only where
        # the schema has that JSON type (no '1.5' -> 1.5, yes -> true, true -> 1), and lists fill tuples
        scenario = Scenario.model_validate_json(json.dumps(merged, allow_nan=True), strict=True,
                                                context={"inputs": reader if reader is not None else InputReader()})
    except ValidationError as exc:
        raise _pydantic_error(exc, merged, locs) from None
    _cross_checks(scenario, locs)
    from eatrun.model.perturbations import check_perturbations
    check_perturbations(scenario, locs, PLANTS.get(scenario.plant.type).plant(scenario.plant))
    from eatrun.scenario.feasibility import refuse_infeasible_path
    _numerically(locs, ("path",), lambda: refuse_infeasible_path(scenario, locs))
    _check_buildable(scenario, locs)
    return scenario


LOOP_FREE_SECTIONS = frozenset({"name", "description", "initial", "metrics", "outputs"})
"""Scenario sections the closed loop (:func:`eatrun.scenario.build.build_loop`) does not read."""


def loop_key(s: Scenario) -> str:
    """The sections of ``s`` the closed loop reads, as JSON: runs with equal keys share a loop."""
    return s.model_dump_json(exclude=set(LOOP_FREE_SECTIONS))


class LeafTemplate:
    """A resolved scenario from which variants that differ only in numeric leaves are
    validated quickly (sweeps: thousands of runs that change ``initial.error.x``, say).

    :meth:`variant` gives the same :class:`Scenario` that :func:`resolve` gives for the
    template's data with those leaves changed, at a fraction of the cost: only the changed
    sections are validated (the same models, strict, in JSON mode, from the template's own
    dump, which holds every default), and the cross-section checks run on the result -
    except the closed-loop checks (input feasibility, building the loop) when no section the
    loop reads changed, for then they are the template's. It returns None when it cannot
    vouch for the result (a key that is not a numeric leaf of the template, any validation
    or check failure), and the caller resolves the run in full, which also gives the error
    with its file and line.
    """

    def __init__(self, scenario: Scenario, inputs: dict[str, InputFile] | None = None) -> None:
        from eatrun.scenario.build import build_loop

        self.scenario = scenario
        self.provided = provided_from(inputs or {})
        self.dump = scenario.model_dump(mode="json")
        self.loop = build_loop(scenario)
        self.plant = PLANTS.get(scenario.plant.type).plant(scenario.plant)
        self.initial_state: Any = None
        """The initial state of the last variant whose loop is the template's (else None)."""

    def _leaf_ok(self, path: tuple[str, ...], value: Any) -> bool:
        if len(path) < 2 or path[0] not in self.dump or isinstance(value, bool) \
                or not isinstance(value, (int, float)):
            return False
        node: Any = self.dump
        for key in path[:-1]:
            if not isinstance(node, dict) or key not in node:
                return False
            node = node[key]
        old = node.get(path[-1], None) if isinstance(node, dict) else None
        return isinstance(old, (int, float)) and not isinstance(old, bool)

    def variant(self, changes: list[tuple[tuple[str, ...], Any]]) -> Scenario | None:
        """The template with each (key path, number) of ``changes`` set, validated; or None."""
        if not all(self._leaf_ok(path, value) for path, value in changes):
            return None
        sections: dict[str, Any] = {}
        for path, value in changes:
            sec = sections.get(path[0])
            if sec is None:
                sec = sections[path[0]] = _copy(self.dump[path[0]])
            node = sec
            for key in path[1:-1]:
                node = node[key]
            node[path[-1]] = value
        try:
            update = {name: type(getattr(self.scenario, name)).model_validate_json(
                json.dumps(data, allow_nan=True), strict=True, context={"inputs": InputReader(self.provided)})
                for name, data in sections.items()}
        except (ValidationError, ValueError):
            return None
        s = self.scenario.model_copy(update=update)
        locs = Locations("<template>")
        self.initial_state = None
        try:
            _cross_checks(s, locs, None if "plant" in sections else self.plant)
            if set(sections) <= LOOP_FREE_SECTIONS:
                from eatrun.scenario.build import initial_state

                self.initial_state = _numerically(locs, ("initial",), lambda: initial_state(s, self.loop))
            else:
                from eatrun.model.perturbations import check_perturbations
                from eatrun.scenario.feasibility import refuse_infeasible_path

                check_perturbations(s, locs, PLANTS.get(s.plant.type).plant(s.plant))
                _numerically(locs, ("path",), lambda: refuse_infeasible_path(s, locs))
                _check_buildable(s, locs)
        except ScenarioError:
            return None
        return s


def _numerically(locs: Locations, path: tuple[str, ...], compute: Callable[[], object]) -> object:
    """Run ``compute``; a numerical failure (overflow, a math domain error, a singular matrix)
    becomes a :class:`ScenarioError` at ``path``.

    Parameters
    ----------
    locs
        Locations of the scenario, for the error.
    path
        The key whose values ``compute`` evaluates.
    compute
        The evaluation.

    Returns
    -------
    object
        What ``compute`` returns.
    """
    import numpy as np

    try:
        with np.errstate(all="ignore"):
            return compute()
    except ScenarioError:
        raise
    except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        reason = exc.args[-1] if exc.args and isinstance(exc.args[-1], str) else type(exc).__name__
        raise _err(locs, path, f"cannot be evaluated with these values ({reason})",
                   "values of a sensible magnitude") from None


def _check_buildable(s: Scenario, locs: Locations) -> None:
    """Build the scenario's path, closed loop and initial state once, so that a value that only
    fails in arithmetic (an overflowing path frequency, say) is an input error, not a crash.

    Parameters
    ----------
    s
        The validated scenario.
    locs
        Its locations, for the error (at ``path``, ``controller`` or ``initial``).
    """
    from eatrun.scenario.build import build_loop, initial_state

    _numerically(locs, ("path",), lambda: PATHS.get(s.path.type)(s.path))
    loop = cast(Any, _numerically(locs, ("controller",), lambda: build_loop(s)))
    _numerically(locs, ("initial",), lambda: initial_state(s, loop))


def _cross_checks(s: Scenario, locs: Locations, plant: Any = None) -> None:
    """Checks across sections; ``plant``: the plant model of ``s.plant`` if already built."""
    spec = PLANTS.get(s.plant.type)
    if plant is None:
        plant = spec.plant(s.plant)
    if s.tracking.form == "section1" and not spec.section1_methods:
        raise _err(locs, ("tracking", "form"), f"the section1 form exists only for the integrator, "
                   f"not for plant '{s.plant.type}'", "lyapunov")
    for name in s.perturbations.saturation.limits:
        if name not in plant.actuator_names:
            exc = UnknownNameError("actuator signal", name, list(plant.actuator_names))
            raise _err(locs, ("perturbations", "saturation", "limits", name),
                       f"{exc.message} for plant '{s.plant.type}'", exc.allowed_text)
    if isinstance(s.perturbations.delta, dict):
        for name in s.perturbations.delta:
            if name not in plant.actuator_names:
                exc = UnknownNameError("actuator signal", name, list(plant.actuator_names))
                raise _err(locs, ("perturbations", "delta", name), f"{exc.message} for plant '{s.plant.type}'",
                           exc.allowed_text)
    for key, value in s.initial.error.model_dump().items():
        if value != 0.0 and key not in spec.initial_error_keys:
            if key in ("x", "y"):
                raise _err(locs, ("initial", "error", key), f"plant '{s.plant.type}' has no {key} coordinate",
                           "0 or omit")
            raise _err(locs, ("initial", "error", key), f"plant '{s.plant.type}' takes no initial {key} error "
                       "(its initial state follows initial.mode)",
                       f"0 or omit; initial.error keys of this plant: {', '.join(spec.initial_error_keys)}")


def _walk_model(model: Any, data: Any, loc: tuple[Any, ...]) -> tuple[tuple[Any, ...], Any]:
    """Strip pydantic's union-tag entries from ``loc`` and find the model owning its last key."""
    clean: list[Any] = []
    cur_data = data
    cur_model = model
    for part in loc:
        if isinstance(cur_data, dict) and part not in cur_data and cur_data.get("type") == part:
            continue  # a discriminated-union tag
        if isinstance(part, str) and (not isinstance(cur_data, (dict, list)) or isinstance(cur_data, list)
                                      or (cur_model is None and part not in cur_data)):
            continue  # a plain union's member name ('float', 'dict[str,float]'): no key of the data
        clean.append(part)
        next_model = None
        if cur_model is not None and hasattr(cur_model, "model_fields") and part in cur_model.model_fields:
            ann = cur_model.model_fields[part].annotation
            cands = [a for a in getattr(ann, "__args__", (ann,)) if hasattr(a, "model_fields")]
            sub = cur_data.get(part) if isinstance(cur_data, dict) else None
            for c in cands:
                lit = c.model_fields.get("type")
                if lit is None or (isinstance(sub, dict) and sub.get("type") == lit.default):
                    next_model = c
            if next_model is None and cands:
                next_model = cands[0]
        cur_model = next_model
        cur_data = cur_data.get(part) if isinstance(cur_data, dict) else (
            cur_data[part] if isinstance(cur_data, list) and isinstance(part, int) and part < len(cur_data)
            else None)
    return tuple(clean), cur_model


def _first_error(exc: ValidationError) -> Any:
    """The error to report: the first one; if it is about one member of a plain union (the
    ``float`` of ``float | dict``), the deepest error under that union, which is usually the
    member the input was meant for (``{T_d: x}``: the mapping's entry, not "not a number")."""
    errors = exc.errors()
    first = errors[0]
    loc = tuple(first["loc"])
    tags = [i for i, part in enumerate(loc) if isinstance(part, str) and ("[" in part or part in _UNION_MEMBERS)]
    if not tags:
        return first
    prefix = loc[: tags[0]]
    same = [e for e in errors if tuple(e["loc"])[: len(prefix)] == prefix]
    return max(same, key=lambda e: len(e["loc"]))


_UNION_MEMBERS = {"float", "int", "str", "bool", "none"}


def _pydantic_error(exc: ValidationError, data: dict[str, Any], locs: Locations) -> ScenarioError:
    err = _first_error(exc)
    path, _ = _walk_model(Scenario, data, tuple(err["loc"]))
    ctx = err.get("ctx") or {}
    kind = err["type"]
    allowed = None
    message = err["msg"]
    if kind == "extra_forbidden":
        _, owner = _walk_model(Scenario, data, tuple(err["loc"])[:-1])
        keys = [k for k in (owner.model_fields if owner is not None else {})]
        close = difflib.get_close_matches(str(path[-1]), keys, n=1)
        message = "unknown key" + (f" (did you mean '{close[0]}'?)" if close else "")
        allowed = "keys here: " + ", ".join(keys) if keys else None
    elif kind == "missing" and path and isinstance(path[-1], int):
        path = path[:-1]
        message = "has too few elements"
        allowed = "a list of two numbers" if path and path[-1] in ("offset", "center", "start", "velocity") \
            else "a list of the right length"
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
        allowed = "a list of " + ("two numbers [lo, hi]" if "limits" in path or "offset" in path
                                  or "center" in path else "the right length")
    elif kind in ("dict_type", "model_type", "model_attributes_type"):
        message = f"must be a mapping, not {_json_kind(err['input'])}"
    elif kind in ("string_type", "string_sub_type"):
        message = f"{_show(err['input'])} is not text"
        allowed = "a string (quote it: \"...\")"
    elif kind == "none_required":
        message = f"{_show(err['input'])} is not allowed"
        allowed = "null"
    return _err(locs, path, message, allowed)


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


_SET_FILE = "<--set>"


def load_scenario(path: str | Path, overrides: list[str] | None = None,
                  inputs: dict[str, InputFile] | None = None) -> LoadedScenario:
    """Load, override, resolve and validate a scenario file.

    Parameters
    ----------
    path
        The scenario file; relative file names in it are taken from its folder.
    overrides
        ``--set KEY=VALUE`` items (relative file names in them: from the current directory).
    inputs
        Files to use instead of reading them again (key -> :class:`eatrun.util.inputs.InputFile`).
    """
    text = read_scenario_text(path)  # read once: the file may be a pipe
    base_dir = os.path.dirname(os.path.abspath(os.fspath(path)))
    return load_scenario_text(text, str(path), overrides, inputs=inputs, base_dir=base_dir)


def load_scenario_text(text: str, file: str = "<string>", overrides: list[str] | None = None,
                       inputs: dict[str, InputFile] | None = None, base_dir: str | None = None,
                       provided: dict[str, tuple[bytes, str | None]] | None = None) -> LoadedScenario:
    """As :func:`load_scenario`, from text (for tests, reloads and the MCAP ``--rerun``).

    Parameters
    ----------
    text, file
        The YAML text and the name its errors carry.
    overrides
        ``--set`` items.
    inputs
        Files an earlier load read, to use again (the same bytes).
    base_dir
        The folder relative file names of ``text`` are taken from (None: the current directory).
    provided
        Absolute path -> (bytes, origin) of embedded copies to use instead of those files
        (``--rerun``).
    """
    data, locs = load_yaml_text(text, file)
    overrides = list(overrides or [])
    if overrides:
        parsed = [parse_override(o) for o in overrides]
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise _err(locs, (), "the scenario must be a mapping", "a mapping")
        data = apply_overrides(data, locs, parsed)
    reader = InputReader({**provided_from(inputs or {}), **(provided or {})})
    scenario = resolve(data, locs, reader, base_dir)
    return LoadedScenario(scenario, file, text, overrides, reader.inputs(), base_dir)


def with_overrides(loaded: LoadedScenario, overrides: list[str]) -> LoadedScenario:
    """The same source with more overrides (used by ``compare`` to set the method); the files it
    read are used again, not read from disk."""
    return load_scenario_text(loaded.text, loaded.source, loaded.overrides + overrides, inputs=loaded.inputs,
                              base_dir=loaded.base_dir)

