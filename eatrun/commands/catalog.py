"""What ``eatrun list`` shows: every registry with a line of documentation per entry."""

from __future__ import annotations

from eatrun.engine.simulate import SOLVERS
from eatrun.model.paths import PATHS
from eatrun.model.perturbations import PERTURBATIONS as REGISTERED
from eatrun.model.plants import PLANTS
from eatrun.model.tracking import METHODS

PERTURBATIONS = {
    "delta": "input scale: applied = (1 + delta) demanded (number, or mapping per actuator signal)",
    "saturation": "clip actuator signals to [lo, hi]; optional anti_windup on integrating inputs",
    "actuator_lag": "first-order lag per actuator signal (time constant, s)",
    "delay": "transport delay per actuator signal (s), read from the solver's dense-output history",
    "parameter_mismatch": "true plant parameter = (1 + value) x the controller's nominal one",
    "wind": "force on the PVTOL: constant + sinusoidal gust + seeded filtered noise (N)",
    "sensor_noise": "seeded Gaussian noise on the measured state (std per state)",
    "custom": "registered (plugin) perturbations by type, applied in the order written; each listed as custom.<type>",
}


def catalog() -> dict[str, list[tuple[str, str]]]:
    out: dict[str, list[tuple[str, str]]] = {}
    out["plants"] = [(n, PLANTS.doc(n)) for n in PLANTS]
    out["controllers"] = [(c, f"for plant '{n}'") for n in PLANTS for c in PLANTS.get(n).controllers]
    out["paths"] = [(n, PATHS.doc(n)) for n in PATHS]
    out["methods"] = [(n, METHODS.doc(n)) for n in METHODS]
    out["perturbations"] = list(PERTURBATIONS.items()) + [
        (f"custom.{n}", f"{REGISTERED.get(n).kind}: {REGISTERED.doc(n)}") for n in REGISTERED]
    out["solvers"] = [(n, "scipy.integrate.odeint (ODEPACK LSODA), the default" if n == "LSODA" else
                       "scipy.integrate." + c + (", stepped from Python" if n == "LSODA_stepped" else ""))
                      for n, c in SOLVERS.items()]
    return out
