"""Integrate a closed loop and return a :class:`SimulationResult` (no I/O here).

The solver is stepped explicitly (scipy's ``OdeSolver`` classes) so every step can be checked:
a non-finite state, a state beyond ``simulation.divergence_bound`` or a singular linearising
map ends the run with status ``diverged`` and the time it happened (refined inside the step by
bisection on the solver's dense output). Output samples come from the dense output of each
step at the fixed grid ``k * output_dt``; nothing is logged inside the right-hand side.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK23, RK45, Radau

from .system import ClosedLoop, LoopSignals

SOLVERS: dict[str, type] = {
    "LSODA": LSODA,
    "RK45": RK45,
    "DOP853": DOP853,
    "RK23": RK23,
    "Radau": Radau,
    "BDF": BDF,
}
"""Tolerance-controlled scipy integrators. LSODA is the default: on the Table 1 runs it needs
about 1,000-2,000 right-hand-side calls at rtol = 1e-8, against 8,000 for RK45 / DOP853
(benchmarks/bench_simulate.py)."""


@dataclass(frozen=True)
class SolverSettings:
    method: str = "LSODA"
    rtol: float = 1e-8
    atol: float = 1e-10
    max_step: float = math.inf
    """Largest solver step, s."""
    divergence_bound: float = 1e6
    """Any |state| above this (SI units) counts as divergence."""


@dataclass
class SimulationResult:
    """The outcome of one run, in the style of scipy's ``OdeResult``.

    Attributes
    ----------
    t : (n,) sample times, s.
    y : (n_y, n) augmented state (plant state then r) at the samples.
    signals : every loop signal at the samples (see :class:`eatrun.system.LoopSignals`).
    status : ``completed``, ``diverged`` or ``solver_failed``.
    message : plain-words account of how the run ended.
    t_event : time of the failure (s), or None when completed.
    """

    loop: ClosedLoop
    t: np.ndarray
    y: np.ndarray
    signals: LoopSignals
    status: str
    message: str
    t_event: float | None
    duration: float
    nfev: int
    n_steps: int
    wall_time: float
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == "completed"


def _check(loop: ClosedLoop, y: np.ndarray, bound: float) -> str | None:
    """Why the state ``y`` is unacceptable, or None."""
    if not np.all(np.isfinite(y)):
        return "non-finite state"
    big = np.abs(y[: loop.n_states]) > bound
    if np.any(big):
        name = loop.plant.state_names[int(np.argmax(big))]
        return f"state {name} = {y[int(np.argmax(big))]:.3g} beyond the divergence bound {bound:g}"
    return loop.controller.singular_reason(tuple(y[: loop.n_states].tolist()))


def _refine(loop: ClosedLoop, sol: Any, t0: float, t1: float, bound: float) -> float:
    """First time in [t0, t1] at which :func:`_check` fails, by bisection on the dense output."""
    lo, hi = t0, t1
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if _check(loop, sol(mid), bound) is None:
            lo = mid
        else:
            hi = mid
    return hi


def simulate(loop: ClosedLoop, y0: np.ndarray, duration: float, output_dt: float,
             settings: SolverSettings = SolverSettings(), t0: float = 0.0) -> SimulationResult:
    """Integrate ``loop`` from ``y0`` at t = t0 for ``duration`` seconds.

    Parameters
    ----------
    loop : the closed loop.
    y0 : initial augmented state (plant state, r).
    duration : simulated time, s.
    output_dt : output sample spacing, s; samples at t0 + k output_dt up to t0 + duration.
    settings : solver choice and tolerances.
    """
    wall0 = time.perf_counter()
    n_out = int(math.floor(duration / output_dt + 1e-9)) + 1
    t_out = np.round(t0 + output_dt * np.arange(n_out), 12)
    t_end = t0 + duration
    Y = np.empty((len(y0), n_out))
    Y[:, 0] = y0
    k = 1
    status, message, t_event = "completed", f"integrated to t = {t_end:g} s", None
    solver_cls = SOLVERS[settings.method]
    solver = solver_cls(loop.rhs, t0, np.asarray(y0, dtype=float), t_end, rtol=settings.rtol,
                        atol=settings.atol, max_step=settings.max_step)
    why = _check(loop, np.asarray(y0, float), settings.divergence_bound)
    if why is not None:
        status, message, t_event = "diverged", f"initial state rejected: {why}", t0
        n_out = 1
    n_steps = 0
    while status == "completed" and solver.status == "running":
        t_prev = solver.t
        try:
            msg = solver.step()
        except (ArithmeticError, ValueError) as exc:
            status, message, t_event = "diverged", f"right-hand side failed: {exc}", t_prev
            break
        n_steps += 1
        if solver.status == "failed":
            status, message, t_event = "solver_failed", f"solver {settings.method}: {msg}", solver.t
            break
        sol = solver.dense_output()
        why = _check(loop, solver.y, settings.divergence_bound)
        t_stop = solver.t
        if why is not None:
            t_stop = _refine(loop, sol, t_prev, solver.t, settings.divergence_bound)
            status, t_event = "diverged", t_stop
            message = f"diverged at t = {t_stop:.6g} s: {why}"
        j = k
        while j < n_out and t_out[j] <= t_stop + 1e-12 * max(1.0, abs(t_stop)):
            j += 1
        if j > k:
            Y[:, k:j] = sol(t_out[k:j])
            k = j
    n_out = k
    t_out, Y = t_out[:n_out], Y[:, :n_out]
    signals = loop.signals(t_out, Y)
    return SimulationResult(loop=loop, t=t_out, y=Y, signals=signals, status=status, message=message,
                            t_event=t_event, duration=duration, nfev=int(solver.nfev), n_steps=n_steps,
                            wall_time=time.perf_counter() - wall0)
