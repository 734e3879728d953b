"""Plugins: your own plant, controller, path, tracking method or perturbation, registered from
outside eatrun.

A *plugin* is a Python module that registers components with the functions below
(:func:`register_plant`, :func:`register_controller`, :func:`register_path`,
:func:`register_method`, :func:`register_perturbation`). eatrun loads plugins

- from installed packages that declare an entry point in the group ``eatrun.plugins``
  (``[project.entry-points."eatrun.plugins"] name = "module:function"``; loading calls the
  function, or imports the module when the entry point names a module);
- from files or module names given on the command line (``eatrun --plugin my_models.py ...``,
  repeatable) or in the Python API (``plugins=[...]``): a file is imported and its
  ``register()`` function, if it has one, is called.

A scenario file never makes eatrun import code: a YAML that names an unregistered type is an
error listing the registered ones. Worker processes (``compare``'s process pool, a sweep's scipy
engine) get the list of loaded plugins (:func:`loaded_plugins`) and load them again
(:func:`load_plugins`, as a pool ``initializer``).

A plugin controller subclasses :class:`LyapunovController` and provides only kernel functions
for u(q, r, t) and V(q, r) (plus its parameters); g = dV/dr at fixed q is derived when it gives
no kernel for g (see :meth:`LyapunovController.derived_g`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.metadata
import importlib.util
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from eatrun.errors import EatrunError
from eatrun.model.base import ControlOutput
from eatrun.model.paths import PATHS
from eatrun.model.perturbations import PERTURBATIONS, RegisteredPerturbation, check_registered_class
from eatrun.model.plants import PLANTS, PlantSpec
from eatrun.model.provenance import entry_point_record, file_record, loading, module_record, provided
from eatrun.model.tracking import METHODS
from eatrun.util.xp import ARRAY, SCALAR

ENTRY_POINT_GROUP = "eatrun.plugins"
PLUGIN_HINT = ("a plugin's type needs its plugin loaded: eatrun --plugin FILE.py (before the command), "
               "plugins=[...] in the Python API, or an installed package with an 'eatrun.plugins' entry point")
"""Appended to the "allowed" part of an unknown-type error."""


class PluginError(EatrunError):
    """A plugin cannot be found, imported or registered (exit code 2)."""


# --------------------------------------------------------------------------- registration


def register_plant(name: str, plant: type, controllers: dict[str, type], defaults: dict[str, Any], *,
                   initial_error_keys: tuple[str, ...], doc: str = "") -> None:
    """Register a plant with its controllers and scenario defaults.

    Parameters
    ----------
    name
        The ``plant.type`` of scenarios; ``plant.Config`` must have ``type: Literal[name]``.
    plant
        The plant class (interface: :class:`eatrun.model.base.Plant`, with ``Config``,
        ``initial_state(ref, error, mode)``).
    controllers
        ``controller.type`` -> controller class (each with a ``Config`` whose ``type`` literal is
        its key).
    defaults
        Scenario values for this plant (at least ``controller`` and ``path`` with their types).
    initial_error_keys
        The ``initial.error`` keys the plant's ``initial_state`` uses.
    """
    PLANTS.register(name, PlantSpec(plant, dict(controllers), defaults, initial_error_keys=initial_error_keys), doc)
    provided(("plant.type", name), plant)
    for cname, cls in controllers.items():
        provided(("controller.type", name, cname), cls)


def register_controller(plant: str, name: str, controller: type) -> None:
    """Add a controller to a registered plant (a built-in one or a plugin's)."""
    spec = PLANTS.get(plant)
    if name in spec.controllers:
        raise ValueError(f"controller type '{name}' registered twice for plant '{plant}'")
    spec.controllers[name] = controller
    provided(("controller.type", plant, name), controller)


def register_path(name: str, path: type, doc: str = "") -> None:
    """Register a path class (``Config`` with ``type: Literal[name]``, ``flat(r, order, xp)``)."""
    PATHS.register(name, path, doc)
    provided(("path.type", name), path)


def register_method(name: str, method: type, doc: str = "") -> None:
    """Register a tracking method (a frozen dataclass with ``k_sigma``, ``a_rt`` fields and
    ``sigma(out, r, t, ref, xp)``), selected by ``tracking.method``."""
    METHODS.register(name, method, doc)
    provided(("tracking.method", name), method)


def register_perturbation(name: str, perturbation: type[RegisteredPerturbation], doc: str = "") -> None:
    """Register a perturbation type, named in scenarios as a key of ``perturbations.custom``.

    Parameters
    ----------
    name
        Its key; ``perturbation.Config`` must have ``type: Literal[name]``.
    perturbation
        A subclass of :class:`RegisteredPerturbation` (``kind`` ``actuator``, ``measurement`` or
        ``force``, ``Config``, ``kernel``, optionally ``names`` and ``make_params``).

    Raises
    ------
    ValueError
        ``perturbation`` is not such a class, or ``name`` is registered already.
    """
    check_registered_class(name, perturbation)
    PERTURBATIONS.register(name, perturbation, doc)
    provided(("perturbations.custom", name), perturbation)


# --------------------------------------------------------------------------- controllers


COMPLEX_STEP_H = 1e-20
"""Step of the complex-step derivative, units of r."""
CENTRAL_H = 1e-3
"""Step of the sixth-order central difference, units of r (truncation ~ h^6 V^(7) / 140)."""
_C6 = ((1, 45.0), (2, -9.0), (3, 1.0))
"""Sixth-order central difference: g = sum_k c_k (V(r + k h) - V(r - k h)) / (60 h)."""


@dataclass(frozen=True)
class LyapunovController:
    """Base of a plugin controller: u from ``control_kernel``, V from ``lyapunov_kernel``, and
    g = dV/dr at fixed state from ``g_kernel`` when given, else derived.

    A subclass sets the class attributes ``name``, ``Config`` (pydantic, ``type`` literal),
    ``control_kernel(p, o, q, X, Y, r, t) -> u`` (a tuple in the plant's ``input_names`` order),
    ``lyapunov_kernel(p, o, q, X, Y) -> V`` and optionally ``g_kernel(p, o, q, X, Y) -> g``; and
    ``make_params()``: the parameter vector p (computed once, at construction). ``X``, ``Y`` are
    the path's derivatives 0..path_order at r. Kernels are written against
    :mod:`eatrun.util.xp`'s primitives, so they take floats and numpy arrays.

    ``g_method`` says how g is derived without ``g_kernel``:

    - ``"complex_step"`` (default): g = Im V(q, r + i h) / h with h = 1e-20, exact to rounding
      (no subtraction). Needs V and the path written with complex-safe operations (arithmetic,
      ``sincos``, ``sqrt``; not comparisons, ``abs``, ``where``, ``clip``): the analytic paths
      sine, circle, line and lemniscate are; where the path is not (a ``TypeError`` or
      ``ValueError`` on complex input, found once when the loop is built), the central
      difference is used.
    - ``"central"``: the sixth-order central difference with h = 1e-3 (six extra V evaluations).

    :attr:`g_derivation` names what is in use: ``analytic``, ``complex_step`` or ``central``.
    """

    name: ClassVar[str] = ""
    Config: ClassVar[type]
    control_kernel: ClassVar[Any]
    lyapunov_kernel: ClassVar[Any]
    g_kernel: ClassVar[Any] = None
    g_method: ClassVar[str] = "complex_step"

    config: Any
    plant: Any
    e_rt_gain: float | None = None
    path: Any = None
    """The loop's path (set by :meth:`bind`), which the derived g evaluates off r."""
    path_order: int = 0
    derivation: str = ""
    params: tuple[float, ...] = field(init=False, default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", tuple(float(v) for v in self.make_params()))

    def make_params(self) -> Sequence[float]:
        """The parameter vector p of the kernels (default: none)."""
        return ()

    @property
    def g_derivation(self) -> str:
        return "analytic" if type(self).g_kernel is not None else (self.derivation or self.g_method)

    def bind(self, path: Any, path_order: int, n_states: int, r0: float = 0.0) -> LyapunovController:
        """This controller with the loop's path (``path_order``: the plant's; ``n_states``: its
        number of states); chooses the g derivation (see the class)."""
        how = "analytic" if type(self).g_kernel is not None else self.g_method
        if how not in ("analytic", "complex_step", "central"):
            raise ValueError(f"g_method of controller '{self.name}' is '{how}'; allowed: complex_step, central")
        bound = dataclasses.replace(self, path=path, path_order=path_order, derivation=how)
        if how == "complex_step":  # one probe: does V of the path at a complex r evaluate?
            q = tuple(0.1 * (i + 1) for i in range(n_states))
            try:
                with np.errstate(all="ignore"):
                    ok = bool(np.all(np.isfinite(np.asarray(bound._complex_step(q, float(r0)), dtype=float))))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                bound = dataclasses.replace(bound, derivation="central")
        return bound

    def _V(self, q: Any, r: Any) -> Any:
        X, Y = self.path.flat(r, self.path_order, ARRAY if isinstance(r, np.ndarray) else SCALAR)
        return type(self).lyapunov_kernel(self.params, 0, q, X, Y)

    def _complex_step(self, q: Any, r: Any) -> Any:
        v = self._V(q, r + 1j * COMPLEX_STEP_H)
        return np.imag(v) / COMPLEX_STEP_H

    def derived_g(self, q: Any, r: Any) -> Any:
        """g = dV/dr at fixed q, by ``g_derivation`` (complex step or sixth-order central)."""
        if self.path is None:
            raise RuntimeError(f"controller '{self.name}' derives g from the path: bind(path, path_order, n_states) it first")
        if self.derivation == "complex_step":
            g = self._complex_step(q, r)
        else:
            h = CENTRAL_H
            g = sum(c * (self._V(q, r + k * h) - self._V(q, r - k * h)) for k, c in _C6) / (60.0 * h)
        return float(g) if type(r) is float else g

    def evaluate(self, q: tuple[Any, ...], r: Any, t: Any, ref: Any, xp: Any) -> ControlOutput:
        X, Y = ref
        p = self.params
        u = tuple(type(self).control_kernel(p, 0, q, X, Y, r, t))
        V = type(self).lyapunov_kernel(p, 0, q, X, Y)
        g = type(self).g_kernel(p, 0, q, X, Y) if type(self).g_kernel is not None else self.derived_g(q, r)
        return ControlOutput(u=u, V=V, g=g, singular=False)

    def singular_reason(self, q: tuple[float, ...], ref: Any = None) -> str | None:
        """Defined everywhere unless a subclass says otherwise."""
        return None


# --------------------------------------------------------------------------- loading

_LOADED: list[str] = []
"""Plugin specs (absolute file paths or module names) loaded in this process, in order."""
_ENTRY_POINTS_LOADED: list[bool] = [False]


def loaded_plugins() -> list[str]:
    """The plugins loaded in this process by :func:`load_plugins` (for worker processes); what
    each one registered and where its code came from: :mod:`eatrun.model.provenance`."""
    return list(_LOADED)


def _call_register(module: Any, target: str) -> None:
    fn: Callable[[], Any] | None = getattr(module, "register", None)
    if callable(fn):
        fn()
    elif fn is not None:
        raise PluginError(f"plugin {target}: 'register' is not a function")


def _load_file(path: Path) -> None:
    name = "eatrun_plugin_" + hashlib.sha1(str(path).encode()).hexdigest()[:12] + "_" + \
        "".join(ch if ch.isalnum() else "_" for ch in path.stem)
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise PluginError(f"plugin {path}: not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        with loading(str(path), lambda: file_record(path)):
            spec.loader.exec_module(module)
            _call_register(module, str(path))
    except EatrunError:
        sys.modules.pop(name, None)
        raise
    except Exception as exc:  # a plugin's own error: reported with its file, not a traceback
        sys.modules.pop(name, None)
        raise PluginError(f"plugin {path}: {type(exc).__name__}: {exc}") from exc


def load_plugin(target: str | Path) -> str:
    """Load one plugin: a ``.py`` file (imported, then its ``register()`` called) or a module
    name (imported, then its ``register()`` called). Loading the same plugin twice does nothing.

    Returns
    -------
    str
        The normalised spec (absolute path, or the module name) recorded in :func:`loaded_plugins`.

    Raises
    ------
    PluginError
        Not found, or the plugin raised while loading or registering.
    """
    text = str(target)
    is_file = text.endswith(".py") or Path(text).exists() or "/" in text or "\\" in text
    key = str(Path(text).resolve()) if is_file else text
    if key in _LOADED:
        return key
    if is_file:
        path = Path(key)
        if not path.is_file():
            raise PluginError(f"plugin {text}: no such file")
        _load_file(path)
    else:
        with loading(text, lambda: module_record(text)):
            try:
                module = importlib.import_module(text)
            except ImportError as exc:
                raise PluginError(f"plugin {text}: cannot import it ({exc}); give a .py file or an installed "
                                  "module") from None
            try:
                _call_register(module, text)
            except EatrunError:
                raise
            except Exception as exc:
                raise PluginError(f"plugin {text}: {type(exc).__name__}: {exc}") from exc
    _LOADED.append(key)
    return key


def load_entry_points() -> list[str]:
    """Load every installed plugin of the ``eatrun.plugins`` entry-point group (once per process).

    Returns
    -------
    list of str
        The entry points' names, in the order loaded.
    """
    if _ENTRY_POINTS_LOADED[0]:
        return []
    _ENTRY_POINTS_LOADED[0] = True
    names = []
    for ep in sorted(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP), key=lambda e: e.name):
        try:
            with loading(f"entry_point:{ep.name}", lambda ep=ep: entry_point_record(ep)):
                obj = ep.load()
                if callable(obj):
                    obj()
                else:
                    _call_register(obj, ep.value)
        except EatrunError:
            raise
        except Exception as exc:
            raise PluginError(f"plugin entry point '{ep.name}' ({ep.value}): {type(exc).__name__}: {exc}") from exc
        names.append(ep.name)
    return names


def load_plugins(plugins: Sequence[str | Path] | None = None) -> list[str]:
    """The installed entry points (once) and then each of ``plugins`` (see :func:`load_plugin`).

    Used as the ``initializer`` of worker processes, with :func:`loaded_plugins` as the argument.
    """
    load_entry_points()
    return [load_plugin(p) for p in plugins or []]
