"""Tests of eatrun.util.registry: names, docs and "did you mean" without imports, lazy
"module:attribute" entries imported on first use, and a PVTOL run importing only its own
components."""

from __future__ import annotations

import pickle
import subprocess
import sys

import pytest

from eatrun.model.paths import PATHS
from eatrun.model.plants import PLANTS
from eatrun.util.registry import Registry, UnknownNameError


def test_a_lazy_entry_is_imported_on_its_first_get() -> None:
    reg: Registry[object] = Registry("thing")
    reg.register("dq", "decimal:Decimal", "a lazy one")
    reg.register("now", int)
    assert reg.names() == ["dq", "now"] and "dq" in reg and reg.doc("dq") == "a lazy one"
    assert not reg.is_loaded("dq") and reg.is_loaded("now") and reg.lazy_targets() == {"dq": "decimal:Decimal"}
    import decimal

    assert reg.get("dq") is decimal.Decimal and reg.is_loaded("dq") and reg.lazy_targets() == {}


@pytest.mark.parametrize("target", ["decimal", "decimal:", ":Decimal", "a:b:c"])
def test_a_lazy_entry_is_module_colon_attribute(target: str) -> None:
    with pytest.raises(ValueError, match="'module:attribute'"):
        Registry("thing").register("x", target)


def test_unknown_names_need_no_import() -> None:
    reg: Registry[object] = Registry("path type")
    reg.register("sine", "eatrun_no_such_module:Sine")  # never imported: only named
    with pytest.raises(UnknownNameError) as info:
        reg.get("sin")
    assert str(info.value) == "unknown path type 'sin' (did you mean 'sine'?); allowed: one of: sine"


def test_every_built_in_entry_resolves_to_its_registered_component() -> None:
    for name in PLANTS:
        spec = PLANTS.get(name)
        assert spec.plant.Config.model_fields["type"].default == name
        assert all(c.Config.model_fields["type"].default == n for n, c in spec.controllers.items())
    for name in PATHS:
        assert PATHS.get(name).Config.model_fields["type"].default == name


def test_built_in_lazy_entries_name_modules_of_their_own_package() -> None:
    """A registry in eatrun.model names eatrun.model modules only (the layering rule of
    tests/test_layout.py, which also takes these names as edges of the import graph)."""
    fresh = subprocess.run([sys.executable, "-c", "from eatrun.model.plants import PLANTS; "
                            "from eatrun.model.paths import PATHS; "
                            "print(*PLANTS.lazy_targets().values(), *PATHS.lazy_targets().values())"],
                           capture_output=True, text=True, check=True, cwd=__file__.rsplit("/tests/", 1)[0])
    targets = fresh.stdout.split()
    assert len(targets) == len(PLANTS.names()) + len(PATHS.names())
    assert all(t.startswith(("eatrun.model.plants.", "eatrun.model.paths.")) for t in targets)


def test_a_pvtol_simulate_imports_only_its_own_components() -> None:
    """A fresh process simulating the PVTOL (API, no output) imports neither the quadrotor's
    modules, the other plants, min_snap and the other paths' modules, nor the MCAP reader."""
    code = ("import sys; from eatrun.api import load_scenario, simulate; "
            "r = simulate(load_scenario('scenarios/pvtol_delayed.yaml')); assert r.status == 'completed'; "
            "print(*sorted(m for m in sys.modules if m.startswith(('eatrun', 'mcap', 'scipy.linalg'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=__file__.rsplit("/tests/", 1)[0])
    loaded = set(out.stdout.split())
    assert {"eatrun.model.plants.pvtol", "eatrun.model.paths.analytic"} <= loaded
    unwanted = {"eatrun.model.plants.quadrotor", "eatrun.model.plants.quadrotor_control",
                "eatrun.model.plants.quadrotor_flat", "eatrun.model.plants.unicycle", "eatrun.model.plants.integrator",
                "eatrun.model.paths.min_snap", "eatrun.model.paths.piecewise", "eatrun.model.paths.spatial",
                "eatrun.scenario.quadrotor_feasibility", "eatrun.io.mcap.reader", "mcap.reader", "scipy.linalg"}
    assert loaded & unwanted == set()


def test_a_scenario_of_named_types_pickles() -> None:
    """The model made for a scenario's own component types pickles by those types."""
    from eatrun.api import load_scenario

    for name in ("pvtol_delayed", "unicycle_circle"):
        s = load_scenario(f"scenarios/{name}.yaml").scenario
        again = pickle.loads(pickle.dumps(s))
        assert type(again) is type(s) and again == s and again.model_dump() == s.model_dump()
