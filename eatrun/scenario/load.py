"""Loading scenarios: YAML data -> defaults merged -> pydantic sections -> cross-section and
closed-loop checks, every error mapped back to ``file:line:col`` (:class:`ScenarioError`).
"""

from __future__ import annotations

import difflib
import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

from pydantic import ValidationError

from eatrun.engine.simulate import SOLVERS
from eatrun.errors import ScenarioError
from eatrun.model.paths import PATHS
from eatrun.model.paths.yaw import YawConfig
from eatrun.model.perturbations import PERTURBATIONS, actuator_group_names
from eatrun.model.plugins import PLUGIN_HINT
from eatrun.model.plants import PLANTS
from eatrun.model.tracking import METHODS
from eatrun.scenario.messages import Collector, _json_kind, pydantic_errors
from eatrun.scenario.sections import (
    GENERIC_DEFAULTS,
    TOP_KEYS,
    LoadedScenario,
    Scenario,
    _copy,
    deep_merge,
    scenario_model_for,
)
from eatrun.scenario.yamlio import Locations, apply_overrides, load_yaml_text, parse_override, read_scenario_text
from eatrun.util.inputs import InputFile, InputReader, provided_from, resolve_paths
from eatrun.util.registry import UnknownNameError
from eatrun.util.xp import SCALAR


def _err(locs: Locations, path: tuple[Any, ...], message: str, allowed: str | None = None) -> ScenarioError:
    return locs.error(path, message, allowed)


def _section_type(data: dict[str, Any], section: str) -> Any:
    sec = data.get(section)
    return sec.get("type") if isinstance(sec, dict) else None


def _check_name(locs: Locations, path: tuple[str, ...], name: Any, allowed: list[str], kind: str,
                plugin_hint: bool = True) -> None:
    """An unknown registry name is an error listing the registered ones; for the component types
    a plugin may register (``plugin_hint``), with how to load a plugin."""
    if name not in allowed:
        exc = UnknownNameError(kind, name, allowed)
        text = exc.allowed_text if allowed else "none is registered (the built-in ones have keys of their own)"
        raise _err(locs, path, exc.message, text + (f" ({PLUGIN_HINT})" if plugin_hint else ""))


def _check_custom_types(found: Collector, locs: Locations, merged: dict[str, Any]) -> None:
    """The keys of ``perturbations.custom`` against the perturbation registry; each entry gets its
    key as its ``type`` (a ``type`` written there must be the key). A bad entry is reported and
    dropped, so the rest is still validated."""
    custom = (merged.get("perturbations") or {}).get("custom")
    if not isinstance(custom, dict):
        return  # pydantic reports a custom that is not a mapping
    for key in list(custom):
        n_before = len(found.errors)
        found.check(_check_name, locs, ("perturbations", "custom", key), key, PERTURBATIONS.names(),
                    "perturbation type")
        value = custom[key]
        if len(found.errors) == n_before and isinstance(value, dict):
            if "type" not in value:
                custom[key] = {"type": key, **value}
            elif value["type"] != key:
                found.add(_err(locs, ("perturbations", "custom", key, "type"), f"the type of this entry is its key "
                               f"'{key}', not {value['type']!r}", f"'{key}', or omit type"))
        if len(found.errors) > n_before:
            del custom[key]


def resolve(data: Any, locs: Locations, reader: InputReader | None = None, base_dir: str | None = None) -> Scenario:
    """Fill defaults, check names and validate.

    Every independent mistake is found before anything is raised: unknown top-level keys,
    sections that are not mappings, unknown names, every field error of the sections, then every
    cross-section and closed-loop check; they are raised together as a
    :class:`~eatrun.errors.ScenarioErrors` (a :class:`ScenarioError` whose fields are the first
    error's), at most :data:`eatrun.scenario.messages.MAX_ERRORS`. Only a missing or unknown
    ``plant.type`` (which decides every default) and a failed field validation (the checks need
    the validated scenario) stop the search early.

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
    found = Collector()
    data = dict(data)
    for key in list(data):
        if key not in TOP_KEYS:
            close = difflib.get_close_matches(str(key), TOP_KEYS, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            found.add(_err(locs, (key,), f"unknown key{hint}", "top-level keys: " + ", ".join(TOP_KEYS)))
            del data[key]
    for sec in ("plant", "controller", "path", "tracking", "initial", "perturbations", "simulation",
                "metrics", "outputs"):
        if sec in data and not isinstance(data[sec], dict):
            found.add(_err(locs, (sec,), f"must be a mapping, not {_json_kind(data[sec])}",
                           f"a mapping of {sec} settings"))
            del data[sec]
    if "name" not in data:
        found.add(_err(locs, (), "required key 'name' is missing", "a scenario name"))
    if "plant" not in data or "type" not in data["plant"]:
        found.raise_if_any(_err(locs, ("plant",), "required key 'plant.type' is missing",
                                "one of: " + ", ".join(PLANTS)))
    plant_type = data["plant"]["type"]
    found.check(_check_name, locs, ("plant", "type"), plant_type, PLANTS.names(), "plant type")
    if plant_type not in PLANTS.names():  # every default depends on it
        found.raise_if_any()
    spec = PLANTS.get(plant_type)
    defaults = deep_merge(GENERIC_DEFAULTS, spec.defaults)
    defaults["plant"] = {"type": plant_type}
    for sec in ("controller", "path"):
        user_type = _section_type(data, sec)
        if user_type is not None and user_type != defaults[sec]["type"]:
            defaults[sec] = {"type": user_type}
    controllers = list(spec.controllers)
    merged = deep_merge(defaults, data)
    for sec, names, kind in (("controller", controllers, f"controller type (plant '{plant_type}')"),
                             ("path", PATHS.names(), "path type")):
        n_before = len(found.errors)
        found.check(_check_name, locs, (sec, "type"), merged[sec]["type"], names, kind)
        if len(found.errors) > n_before:  # validate the rest with the plant's default section
            merged[sec] = _copy(spec.defaults[sec])
            data.pop(sec, None)
    found.check(_check_name, locs, ("tracking", "method"), merged["tracking"].get("method"), METHODS.names(),
                "tracking method")
    found.check(_check_name, locs, ("simulation", "solver"), merged["simulation"].get("solver", "LSODA"),
                list(SOLVERS), "solver", False)
    _check_custom_types(found, locs, merged)
    if found.has_key("tracking.method"):
        merged["tracking"]["method"] = "tt"
    if found.has_key("simulation.solver"):
        merged["simulation"]["solver"] = "LSODA"
    resolve_paths(merged, locs, base_dir)
    try:
        # strict, in JSON mode: a YAML number, string, boolean, list or mapping is taken only where
        # the schema has that JSON type (no '1.5' -> 1.5, yes -> true, true -> 1), and lists fill tuples
        scenario = scenario_model_for(merged).model_validate_json(
            json.dumps(merged, allow_nan=True), strict=True,
            context={"inputs": reader if reader is not None else InputReader()})
    except ValidationError as exc:
        for e in pydantic_errors(exc, merged, locs):
            found.add(e)
        found.raise_if_any()
    found.raise_if_any()
    check_scenario(scenario, locs, found)
    found.raise_if_any()
    _check_buildable(scenario, locs)
    return scenario


def check_scenario(s: Scenario, locs: Locations, found: Collector, plant: Any = None) -> None:
    """Every cross-section and closed-loop check of a validated scenario, each error kept in ``found``.

    Parameters
    ----------
    s
        The validated scenario.
    locs
        Its locations.
    found
        Collects the errors.
    plant
        The plant model of ``s.plant``, if already built.
    """
    from eatrun.model.perturbations import check_custom, check_perturbations
    from eatrun.scenario.feasibility import check_reference, refuse_infeasible_path

    plant = plant if plant is not None else PLANTS.get(s.plant.type).plant(s.plant)
    found.check(_cross_checks, s, locs, plant, found)
    found.check(check_perturbations, s, locs, plant)
    for e in check_custom(s, locs, plant):
        found.add(e)
    if found.has_key("path.type"):  # a 3D path on a planar plant: nothing to evaluate
        return
    found.check(_numerically, locs, ("path",), lambda: refuse_infeasible_path(s, locs))
    found.check(_numerically, locs, ("path",), lambda: check_reference(s, locs, found))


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

    def _leaf_ok(self, path: tuple[Any, ...], value: Any) -> bool:
        """Whether ``path`` names a number of the template (a mapping key, or a list index for a
        list component such as ``("perturbations", "wind", "force", 0)``) and ``value`` is one."""
        if len(path) < 2 or path[0] not in self.dump or isinstance(value, bool) \
                or not isinstance(value, (int, float)):
            return False
        node: Any = self.dump
        for key in path:
            if isinstance(node, dict) and isinstance(key, str) and key in node:
                node = node[key]
            elif isinstance(node, list) and isinstance(key, int) and 0 <= key < len(node):
                node = node[key]
            else:
                return False
        return isinstance(node, (int, float)) and not isinstance(node, bool)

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
        found = Collector()
        loop_free = set(sections) <= LOOP_FREE_SECTIONS
        plant = None if "plant" in sections else self.plant
        try:
            if loop_free and s.initial.r0 == self.scenario.initial.r0:  # the template's loop and reference
                found.check(_cross_checks, s, locs, plant, found)
            else:
                check_scenario(s, locs, found, plant)
            found.raise_if_any()
            if loop_free:
                from eatrun.scenario.build import initial_state

                self.initial_state = _numerically(locs, ("initial",), lambda: initial_state(s, self.loop))
            else:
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


def _finite_path(path: Any, r0: float) -> None:
    """Raise OverflowError unless the path's derivatives 0..4 at r0 are finite."""
    flat = path.flat(float(r0), 4, SCALAR)
    if not all(math.isfinite(v) for axis in flat for v in axis):
        raise OverflowError("Numerical result out of range")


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

    _numerically(locs, ("path",), lambda: _finite_path(PATHS.get(s.path.type)(s.path), s.initial.r0))
    loop = cast(Any, _numerically(locs, ("controller",), lambda: build_loop(s)))
    _numerically(locs, ("initial",), lambda: initial_state(s, loop))


def _cross_checks(s: Scenario, locs: Locations, plant: Any = None, found: Collector | None = None) -> None:
    """Checks across sections; ``plant``: the plant model of ``s.plant`` if already built.
    Each error goes to ``found`` (all of them), or is raised (the first) without one."""
    spec = PLANTS.get(s.plant.type)
    if plant is None:
        plant = spec.plant(s.plant)
    errors: list[ScenarioError] = []
    if s.tracking.form == "section1" and not spec.section1_methods:
        errors.append(_err(locs, ("tracking", "form"), f"the section1 form exists only for the integrator, "
                           f"not for plant '{s.plant.type}'", "lyapunov"))
    signals = [*plant.actuator_names, *actuator_group_names(plant)]
    for name in s.perturbations.saturation.limits:
        if name not in signals:
            exc = UnknownNameError("actuator signal", name, signals)
            errors.append(_err(locs, ("perturbations", "saturation", "limits", name),
                               f"{exc.message} for plant '{s.plant.type}'", exc.allowed_text))
    if isinstance(s.perturbations.delta, dict):
        for name in s.perturbations.delta:
            if name not in signals:
                exc = UnknownNameError("actuator signal", name, signals)
                errors.append(_err(locs, ("perturbations", "delta", name),
                                   f"{exc.message} for plant '{s.plant.type}'", exc.allowed_text))
    planar_plant = getattr(plant, "path_dims", 2) != 3
    path_dims = getattr(PATHS.get(s.path.type), "dims", 2)
    if planar_plant and (path_dims == 3 or len(getattr(s.path, "start", ())) == 3):
        errors.append(_err(locs, ("path", "type"), f"a 3D path for the planar plant '{s.plant.type}'",
                           "a planar path (3D paths are for the quadrotor)"))
    if planar_plant:  # compared with the defaults, not model_fields_set: a resolved file sets every key
        for key, default in (("yaw", YawConfig()), ("z", 1.0)):
            if hasattr(s.path, key) and getattr(s.path, key) != default:
                errors.append(_err(locs, ("path", key), f"plant '{s.plant.type}' is planar: path.{key} is for a "
                                   "3D plant (the quadrotor)", f"omit {key} (or its default)"))
    if s.metrics.window is not None and s.metrics.window[0] > s.simulation.duration:
        errors.append(_err(locs, ("metrics", "window"), f"the window starts at {s.metrics.window[0]:g} s, after the "
                           f"end of the run ({s.simulation.duration:g} s)", "[t0, t1] with t0 <= simulation.duration"))
    for key, value in s.initial.error.model_dump().items():
        if value != 0.0 and key not in spec.initial_error_keys:
            if key in ("x", "y", "z"):
                errors.append(_err(locs, ("initial", "error", key), f"plant '{s.plant.type}' has no {key} "
                                   "coordinate", "0 or omit"))
            else:
                errors.append(_err(locs, ("initial", "error", key), f"plant '{s.plant.type}' takes no initial "
                                   f"{key} error (its initial state follows initial.mode)",
                                   f"0 or omit; initial.error keys of this plant: "
                                   f"{', '.join(spec.initial_error_keys)}"))
    if found is not None:
        for e in errors:
            found.add(e)
    elif errors:
        raise errors[0]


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

