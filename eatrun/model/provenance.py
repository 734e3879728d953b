"""Provenance of plugins: which plugins a process loaded, which one registered each component,
and the record of both that every run folder keeps (``manifest.json`` and ``log.mcap``'s
metadata, key ``plugins``).

A loaded plugin's record (:func:`loaded_records`) says where its code came from:

- ``--plugin FILE.py`` / ``plugins=["FILE.py"]``: ``{"id": the absolute path, "source": "file",
  "module": the file's stem, "path", "sha256": of the file's bytes}``;
- a module name: ``{"id": the name, "source": "module", "module", "path", "sha256"}`` (of the
  module's file, when it has one) and ``"distribution"``, ``"version"`` when an installed
  distribution provides the module;
- an entry point of the group ``eatrun.plugins``: ``{"id": "entry_point:NAME", "source":
  "entry_point", "entry_point": NAME, "value": "module:function", "module", "distribution",
  "version", "path", "sha256"}``;
- a component registered outside any plugin load (a notebook calling ``register_*`` itself):
  ``{"id": "module:NAME", "source": "direct", "module": the registered class's module, "path",
  "sha256"}``.

A run's record (:func:`plugin_provenance`) is ``{"loaded": [records, in load order],
"components": [{"component": "plant.type", "type": ..., "plugin": id}, ...]}``: each component
of its scenario that a plugin provided (the plant, its controller, the path, the tracking
method, every ``perturbations.custom`` type); the built-in ones are not listed.
:func:`check_recorded` compares such a record with this process (``eatrun simulate --rerun``).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.metadata
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from eatrun.errors import EatrunError

_RECORDS: dict[str, dict[str, Any]] = {}
"""Plugin id -> its record, in load order."""
_PROVIDERS: dict[tuple[str, ...], str] = {}
"""(component, type) or ("controller.type", plant, type) -> the id of the plugin that registered it."""
_CURRENT: list[str] = []
"""The ids of the plugins being loaded (innermost last)."""


class MissingPluginError(EatrunError):
    """A run replayed without a plugin it used (exit code 2)."""


def file_sha256(path: str | Path | None) -> str | None:
    """SHA-256 of a file's bytes (None without a readable file)."""
    if not path:
        return None
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def _module_file(module: str) -> str | None:
    mod = sys.modules.get(module)
    f = getattr(mod, "__file__", None)
    return str(Path(f).resolve()) if f else None


def _distribution(module: str) -> tuple[str, str] | None:
    """(name, version) of the installed distribution that provides the top-level package of ``module``."""
    try:
        names = importlib.metadata.packages_distributions().get(module.split(".")[0], [])
        return (names[0], importlib.metadata.version(names[0])) if names else None
    except Exception:  # a broken installation's metadata: no distribution recorded
        return None


def file_record(path: Path) -> dict[str, Any]:
    return {"id": str(path), "source": "file", "module": path.stem, "path": str(path), "sha256": file_sha256(path)}


def module_record(module: str, source: str = "module") -> dict[str, Any]:
    path = _module_file(module)
    rec: dict[str, Any] = {"id": module if source == "module" else f"module:{module}", "source": source,
                           "module": module, "path": path, "sha256": file_sha256(path)}
    dist = _distribution(module)
    if dist is not None:
        rec["distribution"], rec["version"] = dist
    return rec


def entry_point_record(ep: Any) -> dict[str, Any]:
    module = str(getattr(ep, "module", "") or ep.value.split(":")[0])
    path = _module_file(module)
    dist = getattr(ep, "dist", None)
    name_version = (dist.name, dist.version) if dist is not None else _distribution(module)
    return {"id": f"entry_point:{ep.name}", "source": "entry_point", "entry_point": ep.name, "value": ep.value,
            "module": module, "distribution": name_version[0] if name_version else None,
            "version": name_version[1] if name_version else None, "path": path, "sha256": file_sha256(path)}


@contextlib.contextmanager
def loading(plugin_id: str, record: Callable[[], dict[str, Any]]) -> Iterator[None]:
    """Components registered inside this block are the plugin ``plugin_id``'s; when the block ends
    without an error, ``record()`` (made then, once the plugin's module is imported) is kept."""
    _CURRENT.append(plugin_id)
    try:
        yield
    except BaseException:
        for key in [k for k, v in _PROVIDERS.items() if v == plugin_id]:
            del _PROVIDERS[key]
        raise
    finally:
        _CURRENT.pop()
    _RECORDS[plugin_id] = {**record(), "id": plugin_id}


def provided(component: tuple[str, ...], obj: Any) -> None:
    """Record that the plugin being loaded (else the module of ``obj``) registered ``component``."""
    if _CURRENT:
        _PROVIDERS[component] = _CURRENT[-1]
        return
    rec = module_record(str(getattr(obj, "__module__", None) or "__main__"), source="direct")
    _RECORDS.setdefault(rec["id"], rec)
    _PROVIDERS[component] = rec["id"]


def loaded_records() -> list[dict[str, Any]]:
    """The records of every plugin this process loaded (and of direct registrations), in order."""
    return [dict(r) for r in _RECORDS.values()]


def _components(s: Any) -> list[tuple[tuple[str, ...], dict[str, Any]]]:
    plant = s.plant.type
    out = [(("plant.type", plant), {"component": "plant.type", "type": plant}),
           (("controller.type", plant, s.controller.type),
            {"component": "controller.type", "type": s.controller.type, "plant": plant}),
           (("path.type", s.path.type), {"component": "path.type", "type": s.path.type}),
           (("tracking.method", s.tracking.method), {"component": "tracking.method", "type": s.tracking.method})]
    for name in getattr(s.perturbations, "custom", {}):
        out.append((("perturbations.custom", name), {"component": "perturbations.custom", "type": name}))
    return out


def plugin_provenance(s: Any) -> dict[str, Any]:
    """What a run folder records of plugins (see the module docstring), for the scenario ``s``."""
    components = [{**entry, "plugin": _PROVIDERS[key]} for key, entry in _components(s) if key in _PROVIDERS]
    return {"loaded": loaded_records(), "components": components}


def _describe(rec: dict[str, Any]) -> str:
    name = rec.get("module") or rec.get("id")
    if rec.get("source") == "file":
        return f"plugin {name} (file {rec.get('path')}, sha256 {str(rec.get('sha256'))[:12]}...)"
    if rec.get("source") == "entry_point":
        dist = f" of {rec.get('distribution')} {rec.get('version')}" if rec.get("distribution") else ""
        return f"plugin {name} (entry point '{rec.get('entry_point')}' = {rec.get('value')}{dist})"
    if rec.get("source") == "module":
        return f"plugin {name} (module" + (f", {rec.get('path')})" if rec.get("path") else ")")
    return f"module {name} (registered outside a plugin" + (f", {rec['path']})" if rec.get("path") else ")")


def _how_to_load(recs: list[dict[str, Any]]) -> str:
    options = [f"--plugin {r.get('path') if r.get('source') == 'file' else r.get('module')}" for r in recs
               if r.get("source") != "entry_point"]
    dists = sorted({str(r.get("distribution") or "the package that declares it") for r in recs
                    if r.get("source") == "entry_point"})
    how = [f"eatrun {' '.join(options)} simulate ... --rerun (plugins=[...] in the Python API)"] if options else []
    return "; ".join(how + [f"install {d}" for d in dists])


def _registered(entry: dict[str, Any]) -> bool:
    from eatrun.model.paths import PATHS
    from eatrun.model.perturbations import PERTURBATIONS
    from eatrun.model.plants import PLANTS
    from eatrun.model.tracking import METHODS

    kind, name = entry.get("component"), entry.get("type")
    if kind == "plant.type":
        return name in PLANTS
    if kind == "controller.type":
        return entry.get("plant") in PLANTS and name in PLANTS.get(entry.get("plant")).controllers
    registry = {"path.type": PATHS, "tracking.method": METHODS, "perturbations.custom": PERTURBATIONS}.get(str(kind))
    return registry is None or name in registry


def check_recorded(recorded: Any, where: str) -> list[dict[str, Any]]:
    """Compare the ``plugins`` record of a run (read back from ``where``) with this process.

    Returns
    -------
    list of dict
        For each component whose plugin is loaded now from a file with another SHA-256:
        ``{"component", "type", "plugin", "recorded_sha256", "sha256"}``.

    Raises
    ------
    MissingPluginError
        A component the run used is not registered: names the plugin that provided it and how
        to load it.
    """
    if not isinstance(recorded, dict):
        return []
    records = {r.get("id"): r for r in recorded.get("loaded") or [] if isinstance(r, dict)}
    changed = []
    missing: dict[Any, list[str]] = {}
    for entry in recorded.get("components") or []:
        if not isinstance(entry, dict):
            continue
        rec = records.get(entry.get("plugin"), {"id": entry.get("plugin"), "module": entry.get("plugin")})
        if not _registered(entry):
            missing.setdefault(rec.get("id"), []).append(f"{entry.get('component')} '{entry.get('type')}'")
            continue
        key = (("controller.type", str(entry.get("plant")), str(entry.get("type")))
               if entry.get("component") == "controller.type" else (str(entry.get("component")), str(entry.get("type"))))
        now = _RECORDS.get(_PROVIDERS.get(key, ""), {})
        if rec.get("sha256") and now.get("sha256") and now["sha256"] != rec["sha256"]:
            changed.append({"component": entry.get("component"), "type": entry.get("type"), "plugin": now.get("id"),
                            "recorded_sha256": rec["sha256"], "sha256": now["sha256"]})
    if missing:
        recs = [records.get(k, {"id": k, "module": k}) for k in missing]
        used = "; ".join(f"{', '.join(what)} from {_describe(r)}" for r, what in zip(recs, missing.values()))
        raise MissingPluginError(f"{where}: the run used {used}, not loaded in this process; load "
                                 f"{'it' if len(recs) == 1 else 'them'}: {_how_to_load(recs)}")
    return changed
