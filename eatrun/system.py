"""The closed loop: plant + controller + path + rate law + perturbation wrappers.

The augmented state is y = (q, r): the plant's state and the path parameter. One function,
:meth:`ClosedLoop.evaluate`, computes every signal of the loop from (t, y) in either array
namespace; the solver's right-hand side and the logged output samples both come from it, so
what is logged is exactly what was integrated.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .xp import ARRAY, SCALAR


@dataclass(frozen=True)
class LoopSignals:
    """Every signal of the loop at one instant or over samples (floats or arrays)."""

    q: tuple[Any, ...]
    r: Any
    ref: Any
    sigma: Any
    V: Any
    g: Any
    u: tuple[Any, ...]
    a_pre: tuple[Any, ...]
    """Actuator signals after the non-saturating wrappers (delta), before clipping."""
    a: tuple[Any, ...]
    """Applied actuator signals."""
    singular: Any
    dy: tuple[Any, ...]


@dataclass(frozen=True)
class ClosedLoop:
    plant: Any
    controller: Any
    path: Any
    rate: Any
    pre: tuple[Any, ...]
    sat: tuple[Any, ...]

    @property
    def n_states(self) -> int:
        return len(self.plant.state_names)

    def evaluate(self, t: Any, y: Any, xp: Any) -> LoopSignals:
        n = self.n_states
        q = tuple(y[:n])
        r = y[n]
        ref = self.path.flat(r, self.plant.path_order, xp)
        out = self.controller.evaluate(q, r, t, ref, xp)
        sigma = self.rate.sigma(out, r, t, ref, xp)
        a = self.plant.actuators(q, out.u)
        for w in self.pre:
            a = w.apply(a, q, xp)
        a_pre = a
        for w in self.sat:
            a = w.apply(a, q, xp)
        dq = self.plant.rhs(q, a, xp)
        return LoopSignals(q, r, ref, sigma, out.V, out.g, out.u, a_pre, a, out.singular, (*dq, sigma))

    def rhs(self, t: float, y: np.ndarray) -> list[float]:
        """dy/dt for scalar solvers (y a 1-D array)."""
        return list(self.evaluate(t, y.tolist(), SCALAR).dy)

    def rhs_batch(self, t: Any, Y: np.ndarray) -> np.ndarray:
        """dy/dt with y along axis 0 and samples or runs along axis 1."""
        s = self.evaluate(t, list(Y), ARRAY)
        return np.array(np.broadcast_arrays(*s.dy))

    def signals(self, t: np.ndarray, Y: np.ndarray) -> LoopSignals:
        """All signals at sample times ``t`` (shape (n,)) for states ``Y`` (shape (n_y, n))."""
        return self.evaluate(t, list(Y), ARRAY)
