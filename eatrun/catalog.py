"""What ``eatrun list`` shows: every registry with a line of documentation per entry."""

from __future__ import annotations

from .models import PLANTS
from .paths import PATHS
from .simulate import SOLVERS
from .tracking import METHODS

PERTURBATIONS = {
    "delta": "input scale: applied = (1 + delta) demanded (number, or mapping per actuator signal)",
    "saturation": "clip actuator signals to [lo, hi]; optional anti_windup on integrating inputs",
}


def catalog() -> dict[str, list[tuple[str, str]]]:
    out: dict[str, list[tuple[str, str]]] = {}
    out["plants"] = [(n, PLANTS.doc(n)) for n in PLANTS]
    out["controllers"] = [(c, f"for plant '{n}'") for n in PLANTS for c in PLANTS.get(n).controllers]
    out["paths"] = [(n, PATHS.doc(n)) for n in PATHS]
    out["methods"] = [(n, METHODS.doc(n)) for n in METHODS]
    out["perturbations"] = list(PERTURBATIONS.items())
    out["solvers"] = [(n, "scipy.integrate." + c.__name__) for n, c in SOLVERS.items()]
    return out
