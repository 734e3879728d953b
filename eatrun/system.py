"""The closed loop: plant + controller + path + rate law + perturbation wrappers.

The augmented state is y = (q, r): the plant's state and the path parameter. One function,
:meth:`ClosedLoop.evaluate`, computes every signal of the loop from (t, y) in either array
namespace; the solver's right-hand side and the logged output samples both come from it, so
what is logged is exactly what was integrated.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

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

    n_states: int = field(init=False, repr=False, compare=False)
    """Number of plant states (the augmented state adds r)."""

    uses_loop: bool = field(init=False, repr=False, compare=False)
    """The rate law needs the loop (q', other (q, r)): see :mod:`eatrun.tracking`."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_states", len(self.plant.state_names))
        object.__setattr__(self, "uses_loop", bool(getattr(self.rate, "uses_loop", False)))

    def _core(self, t: Any, y: Any, xp: Any) -> tuple[Any, ...]:
        """The loop's signals at (t, y) as a plain tuple (no object construction: the solver's
        right-hand side calls this ~1,500 times per run)."""
        n = self.n_states
        q = tuple(y[:n])
        r = y[n]
        ref = self.path.flat(r, self.plant.path_order, xp)
        out = self.controller.evaluate(q, r, t, ref, xp)
        a = self.plant.actuators(q, out.u)
        for w in self.pre:
            a = w.apply(a, q, xp)
        a_pre = a
        for w in self.sat:
            a = w.apply(a, q, xp)
        dq = self.plant.rhs(q, a, xp)
        if self.uses_loop:  # a projection (PF) needs q' and evaluations at other (q, r)
            sigma = self.rate.sigma_loop(self, q, r, t, ref, out, dq, xp)
        else:
            sigma = self.rate.sigma(out, r, t, ref, xp)
        return q, r, ref, out, sigma, a_pre, a, dq

    def evaluate(self, t: Any, y: Any, xp: Any) -> LoopSignals:
        q, r, ref, out, sigma, a_pre, a, dq = self._core(t, y, xp)
        return LoopSignals(q, r, ref, sigma, out.V, out.g, out.u, a_pre, a, out.singular, (*dq, sigma))

    def rhs(self, t: float, y: np.ndarray) -> list[float]:
        """dy/dt for scalar solvers (y a 1-D array)."""
        c = self._core(t, y.tolist(), SCALAR)
        return [*c[7], c[4]]

    def scalar_rhs(self) -> Callable[[float, list[float]], list[float]]:
        """dy/dt as a closure over lists of floats: the same chain as :meth:`_core` with every
        attribute looked up once (the fast path inside ``odeint``, ~1.5 us less per call)."""
        flat, order = self.path.flat, self.plant.path_order
        control, rate, actuators = self.controller.evaluate, self.rate.sigma, self.plant.actuators
        wrappers = tuple(w.apply for w in (*self.pre, *self.sat))
        plant_rhs, n, xp = self.plant.rhs, self.n_states, SCALAR
        if self.uses_loop:
            core = self._core

            def rhs_loop(t: float, y: list[float]) -> list[float]:
                c = core(t, y, xp)
                return [*c[7], c[4]]

            return rhs_loop

        def rhs(t: float, y: list[float]) -> list[float]:
            q = y[:n]
            r = y[n]
            ref = flat(r, order, xp)
            out = control(q, r, t, ref, xp)
            a = actuators(q, out.u)
            for apply in wrappers:
                a = apply(a, q, xp)
            return [*plant_rhs(q, a, xp), rate(out, r, t, ref, xp)]

        return rhs

    def rhs_batch(self, t: Any, Y: np.ndarray) -> np.ndarray:
        """dy/dt with y along axis 0 and samples or runs along axis 1."""
        s = self.evaluate(t, list(Y), ARRAY)
        return np.array(np.broadcast_arrays(*s.dy))

    def signals(self, t: np.ndarray, Y: np.ndarray) -> LoopSignals:
        """All signals at sample times ``t`` (shape (n,)) for states ``Y`` (shape (n_y, n))."""
        return self.evaluate(t, list(Y), ARRAY)
