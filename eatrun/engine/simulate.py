"""Integrate a closed loop and return a :class:`SimulationResult` (no I/O here).

Two engines, one contract:

- ``LSODA`` (the default) runs ODEPACK's LSODA through :func:`scipy.integrate.odeint` (called as
  :func:`eatrun.engine.odepack.odeint`, which skips scipy.integrate's 0.5 s package import), whose
  Fortran loop calls the Python right-hand side with no per-step Python overhead (about 8x
  faster than stepping ``scipy.integrate.LSODA``: benchmarks/bench_simulate.py). Output
  samples are LSODA's own interpolant at the grid ``k * output_dt``. Every sample is then
  checked; from the first sample that fails a check (or where the right-hand-side guard fired,
  or LSODA stopped), the run is continued by the stepped engine below, which finds the time.
- Every other name (``RK45``, ``DOP853``, ``Radau``, ``BDF``, ``RK23``, and ``LSODA_stepped``),
  and every loop with a transport delay (whose right-hand side reads the accepted past:
  the step is then at most the shortest delay),
  steps a scipy ``OdeSolver`` explicitly so every step can be checked: a non-finite state, a
  state beyond ``simulation.divergence_bound`` or a singular linearising map ends the run with
  status ``diverged`` and the time it happened (refined inside the step by bisection on the
  solver's dense output). Output samples come from the dense output of each step.

Nothing is logged inside the right-hand side.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eatrun.engine.odepack import odeint
from eatrun.model.system import ClosedLoop, LoopSignals
from eatrun.util.xp import SCALAR

SOLVERS: dict[str, str] = {
    "LSODA": "LSODA",
    "LSODA_stepped": "LSODA",
    "RK45": "RK45",
    "DOP853": "DOP853",
    "RK23": "RK23",
    "Radau": "Radau",
    "BDF": "BDF",
}
"""Tolerance-controlled scipy integrators. LSODA is the default: on the Table 1 runs it needs
about 1,000-2,000 right-hand-side calls at rtol = 1e-8, against 8,000 for RK45 / DOP853
(benchmarks/bench_simulate.py). ``LSODA`` runs through ``odeint``; ``LSODA_stepped`` is the
same method stepped from Python (slower, checked at every step). Values: the
``scipy.integrate`` class names (imported when a run needs them, :func:`solver_class`, so that
loading and validating scenarios, and sweeps on the compiled engine, do not import
scipy.integrate)."""


def solver_class(name: str) -> type:
    """The ``scipy.integrate`` OdeSolver class of the solver ``name`` (a :data:`SOLVERS` key)."""
    import scipy.integrate

    return getattr(scipy.integrate, SOLVERS[name])


@dataclass(frozen=True)
class SolverSettings:
    method: str = "LSODA"
    rtol: float = 1e-8
    atol: float = 1e-10
    max_step: float = math.inf
    """Largest solver step, s."""
    divergence_bound: float = 1e6
    """Any |state| above this (SI units) counts as divergence."""
    max_steps: int = 100_000
    """Steps of the stepped engine after which the run ends ``solver_failed`` (a solver crawling
    with tiny steps, e.g. at a discontinuity it cannot resolve, ends instead of hanging)."""
    rhs: str = "auto"
    """Right-hand side inside ``LSODA``: ``python``; ``compiled`` (the loop's generated kernel,
    where the loop has one; the first use of a loop structure on a machine compiles it, a few
    seconds); ``auto``: compiled once :func:`eatrun.scenario.warmup.warm_up` ran in this process
    (benchmarks), else Python: a single ``eatrun simulate`` never waits for a compile, and a
    run's numbers never depend on what the process did before."""


@dataclass
class SimulationResult:
    """The outcome of one run, in the style of scipy's ``OdeResult``.

    Attributes
    ----------
    t : (n,) sample times, s.
    y : (n_y, n) augmented state (plant state then r) at the samples.
    signals : every loop signal at the samples (see :class:`eatrun.model.system.LoopSignals`).
    status : ``completed``, ``diverged``, ``solver_failed`` or ``projection_undefined`` (PF).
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


def _check(loop: ClosedLoop, y: np.ndarray, bound: float, t: float) -> tuple[str, str] | None:
    """(status, why) when the state ``y`` (plant state, then r) at time t is unacceptable, or None.

    ``diverged``: non-finite, beyond the bound, or the controller singular there; a rate law's
    own ``check`` (the PF projection) names its status (``projection_undefined``).
    """
    if not np.all(np.isfinite(y)):
        return "diverged", "non-finite state"
    big = np.abs(y) > bound
    if np.any(big):
        i = int(np.argmax(big))
        ctrl_names = tuple(getattr(loop.controller, "state_names", ()))
        n, nc = loop.n_states, loop.n_ctrl
        name = (loop.plant.state_names[i] if i < n else ctrl_names[i - n] if i < n + nc else
                "r" if i == len(y) - 1 else f"perturbation state {i - n - nc}")
        return "diverged", f"state {name} = {y[i]:.3g} beyond the divergence bound {bound:g}"
    ref = loop.path.flat(float(y[-1]), loop.plant.path_order, SCALAR)
    q = tuple(y[: loop.n_states].tolist())
    if loop.n_ctrl:  # a dynamic controller's singularity may lie in its own states (flat_dynamic's thrust)
        why = loop.controller.singular_reason(q, ref, tuple(y[loop.n_states:loop.n_states + loop.n_ctrl].tolist()))
    else:
        why = loop.controller.singular_reason(q, ref)
    if why is not None:
        return "diverged", why
    rate_check = getattr(loop.rate, "check", None)
    if rate_check is not None:
        why = rate_check(loop, t, y)
        if why is not None:
            return getattr(loop.rate, "failure_status", "diverged"), why
    return None


RATE_CHECK_STRIDE = 10
"""A rate law's ``check`` (a scan along the path) runs on every 10th output sample of the odeint
engine; from the first failing one, the stepped engine (which checks every step) takes over."""


def _bad_samples(loop: ClosedLoop, t: np.ndarray, Y: np.ndarray, bound: float) -> tuple[np.ndarray, LoopSignals | None]:
    """Mask over samples (columns of Y) that :func:`_check` would reject, and the signals at
    every sample when none is rejected (so they are computed once)."""
    with np.errstate(all="ignore"):
        bad = ~np.all(np.isfinite(Y), axis=0) | np.any(np.abs(Y) > bound, axis=0)
        if bad.any():
            return bad, None
        sig = loop.signals(t, Y)
        bad = np.array(np.broadcast_to(np.asarray(sig.singular, dtype=bool), bad.shape))
        sing = bad | ~np.isfinite(np.broadcast_to(np.asarray(sig.sigma, dtype=float), bad.shape))
    rate_check = getattr(loop.rate, "check", None)
    if rate_check is not None:
        last = int(np.argmax(sing)) if sing.any() else len(t)
        for k in range(0, last, RATE_CHECK_STRIDE):
            if rate_check(loop, float(t[k]), Y[:, k]) is not None:
                bad[max(k - RATE_CHECK_STRIDE + 1, 0):k + 1] = True
                break
    bad |= sing
    return bad, (None if bad.any() else sig)


def _sigma_around(loop: ClosedLoop, t: float, y: np.ndarray, h: float = 1e-6) -> tuple[float, float] | None:
    """sigma with r moved to r - h and to r + h (the rest of y kept), or None where undefined."""
    lo, hi = np.array(y, dtype=float), np.array(y, dtype=float)
    lo[-1] -= h
    hi[-1] += h
    try:
        return (float(loop.evaluate(t, lo.tolist(), SCALAR).sigma),
                float(loop.evaluate(t, hi.tolist(), SCALAR).sigma))
    except (ArithmeticError, ValueError):
        return None


def _trapped_r(loop: ClosedLoop, t: float, y: np.ndarray) -> str | None:
    """A diagnosis for a solver failure: r at a point where sigma jumps from > 0 to < 0 (a
    path with a velocity jump, e.g. ``corner``, under EAT: r cannot pass, the rate law's
    Filippov solution slides with sigma = 0 there, and a smooth ODE solver stalls)."""
    around = _sigma_around(loop, t, y)
    if around is None:
        return None
    s_lo, s_hi = around
    if s_lo > 0.0 > s_hi:
        return (f"r is trapped at r = {y[-1]:.6g}: sigma = {s_lo:.3g} just before and {s_hi:.3g} just after (the "
                "path's derivatives jump there; the rate law's solution slides at sigma = 0, which a smooth ODE "
                "solver cannot step over)")
    return None


def _refine(loop: ClosedLoop, sol: Any, t0: float, t1: float, bound: float) -> float:
    """First time in [t0, t1] at which :func:`_check` fails, by bisection on the dense output."""
    lo, hi = t0, t1
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if _check(loop, sol(mid), bound, mid) is None:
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
    y0 = np.asarray(y0, dtype=float)
    signals = None
    if loop.history is not None:
        loop.history.reset(t0, y0)
    if loop.max_step < settings.max_step:  # a delay reads only the accepted past
        settings = dataclasses.replace(settings, max_step=loop.max_step)
    holds: list[list[float]] = []
    if settings.method == "LSODA" and loop.history is None:
        t, Y, status, message, t_event, nfev, n_steps, signals = _run_odeint(loop, y0, t_out, settings, holds)
    else:
        t, Y, status, message, t_event, nfev, n_steps = _run_stepped(loop, y0, t_out, settings, holds)
    if signals is None:
        signals = loop.signals(t, Y)
    if holds:  # r was held (sliding at a path discontinuity): sigma = r' = 0 there
        held = np.zeros(t.shape, dtype=bool)
        for a, b, _ in holds:
            held |= (t >= a - 1e-12) & (t <= b + 1e-12)
        sigma = np.where(held, 0.0, np.broadcast_to(np.asarray(signals.sigma, dtype=float), t.shape))
        dy = (*signals.dy[:-1], np.where(held, 0.0, np.broadcast_to(np.asarray(signals.dy[-1], dtype=float), t.shape)))
        signals = dataclasses.replace(signals, sigma=sigma, dy=dy)
    return SimulationResult(loop=loop, t=t, y=Y, signals=signals, status=status, message=message,
                            t_event=t_event, duration=duration, nfev=nfev, n_steps=n_steps,
                            wall_time=time.perf_counter() - wall0)


_Run = tuple[np.ndarray, np.ndarray, str, str, "float | None", int, int]


def _odeint_rhs(loop: ClosedLoop, settings: SolverSettings) -> tuple[Any, tuple[Any, ...], np.ndarray]:
    """The right-hand side for ``odeint(f, ..., args=args, tfirst=True)`` and its guard array.

    Guard: a state that is non-finite or beyond the bound (or a right-hand side that fails)
    gives dy/dt = 0 and lowers ``guard[0]`` to that time, so the Fortran loop never sees an
    exception and the stepped engine can take over from there. A non-finite dy/dt from the
    Python right-hand side needs no test: LSODA's error test then fails and it stops.
    The compiled right-hand side (:mod:`eatrun.engine.compiled`, see ``SolverSettings.rhs``) implements
    the same guard.
    """
    guard = np.array([math.inf])
    if settings.rhs in ("compiled", "auto") and not (settings.rhs == "auto" and "eatrun.engine.compiled" not in
                                                     sys.modules):
        from eatrun.engine import compiled

        spec = compiled.kernel_spec(loop, settings.divergence_bound) if compiled.HAVE_NUMBA else None
        if spec is not None and (settings.rhs == "compiled" or compiled.jit.WARM):
            return compiled.rhs_function(spec), (spec.F, guard), guard
    rhs = loop.scalar_rhs()
    bound = settings.divergence_bound
    isfinite = math.isfinite

    def f(t: float, y: np.ndarray) -> list[float]:
        yl = y.tolist()
        if not (isfinite(sum(yl)) and max(map(abs, yl)) <= bound):
            guard[0] = min(guard[0], t)
            return [0.0] * len(yl)
        try:
            return rhs(t, yl)
        except (ArithmeticError, ValueError):
            guard[0] = min(guard[0], t)
            return [0.0] * len(yl)

    return f, (), guard


def _run_odeint(loop: ClosedLoop, y0: np.ndarray, t_out: np.ndarray,
                settings: SolverSettings, holds: list[list[float]] | None = None) -> tuple[Any, ...]:
    """LSODA through ``odeint``; hands over to :func:`_run_stepped` at the first bad sample."""
    bound = settings.divergence_bound
    f, args, guard = _odeint_rhs(loop, settings)

    if len(t_out) == 1:
        Y = y0[:, None].copy()
        nfev = n_steps = 0
        ok = True
    else:

        sol, info = odeint(f, y0, t_out, args, rtol=settings.rtol, atol=settings.atol,
                           hmax=0.0 if math.isinf(settings.max_step) else settings.max_step, mxstep=50_000)
        Y = sol.T
        ok = info["message"].startswith("Integration successful")
        reached = len(t_out)
        if not ok:
            # Rows after LSODA stopped are not written: keep the prefix whose times were reached.
            tcur = np.asarray(info["tcur"])
            valid = np.concatenate([[True], (tcur >= t_out[1:] - 1e-12) & (tcur <= t_out[-1] + 1.0)])
            reached = int(np.argmin(valid)) if not valid.all() else len(t_out)
        nst = np.asarray(info["nst"])
        nfe = np.asarray(info["nfe"])
        last = max(reached - 2, 0)
        n_steps = int(nst[last]) if len(nst) else 0
        nfev = int(nfe[last]) if len(nfe) else 0
        bad, signals = _bad_samples(loop, t_out[:reached], Y[:, :reached], bound)
        first_bad = int(np.argmax(bad)) if bad.any() else reached
        first_guard = int(np.searchsorted(t_out, guard[0], side="left"))
        handover = min(first_bad, first_guard, reached)
        if handover >= len(t_out):
            return t_out, Y, "completed", f"integrated to t = {t_out[-1]:g} s", None, nfev, n_steps, signals
        if handover == 0:
            return (*_run_stepped(loop, y0, t_out, settings, holds), None)
        # Continue from the last good sample with the stepped engine (it finds the time).
        k = handover - 1
        t2, Y2, status, message, t_event, nfev2, steps2 = _run_stepped(loop, Y[:, k].copy(), t_out[k:],
                                                                        settings, holds)
        return (np.concatenate([t_out[:k], t2]), np.concatenate([Y[:, :k], Y2], axis=1), status, message,
                t_event, nfev + nfev2, n_steps + steps2, None)
    return t_out, Y, "completed", f"integrated to t = {t_out[-1]:g} s", None, nfev, n_steps, None


def _run_stepped(loop: ClosedLoop, y0: np.ndarray, t_out: np.ndarray, settings: SolverSettings,
                 holds: list[list[float]] | None = None) -> _Run:
    """Step a scipy ``OdeSolver`` from t_out[0], checking every step; samples at ``t_out``.

    Sliding at a path discontinuity: when the solver fails where r is trapped (sigma > 0 just
    before r, < 0 just after: see :func:`_trapped_r`), the Filippov solution keeps r there with
    sigma = 0. The run then goes on with r held until sigma just after r turns positive (or
    sigma just before turns negative), and each such interval [t_start, t_end, r] is appended
    to ``holds``.
    """
    t0, t_end = float(t_out[0]), float(t_out[-1])
    n_out = len(t_out)
    Y = np.empty((len(y0), n_out))
    Y[:, 0] = y0
    k = 1
    status, message, t_event = "completed", f"integrated to t = {t_end:g} s", None
    fail = _check(loop, np.asarray(y0, float), settings.divergence_bound, t0)
    if fail is not None:
        return t_out[:1], Y[:, :1], fail[0], f"initial state rejected: {fail[1]}", t0, 0, 0
    if n_out == 1:
        return t_out, Y, status, message, None, 0, 0
    solver_cls = solver_class(settings.method)
    holds = [] if holds is None else holds

    def rhs_held(t: float, y: np.ndarray) -> list[float]:
        dy = loop.rhs(t, y)
        dy[-1] = 0.0
        return dy

    def start(rhs: Any, t: float, y: np.ndarray) -> Any:
        return solver_cls(rhs, t, np.asarray(y, dtype=float), t_end, rtol=settings.rtol, atol=settings.atol,
                          max_step=settings.max_step)

    try:  # the constructors evaluate the right-hand side (initial step selection)
        solver = start(loop.rhs, t0, y0)
    except (ArithmeticError, ValueError) as exc:
        message = f"stopped at t = {t0:.6g} s: {exc}" if hasattr(exc, "status") else f"right-hand side failed: {exc}"
        return t_out[:1], Y[:, :1], getattr(exc, "status", "diverged"), message, t0, 0, 0
    n_steps = nfev_done = 0
    held: float | None = None
    while status == "completed" and solver.status == "running":
        t_prev = solver.t
        try:
            with warnings.catch_warnings():  # the failure is reported as a status, not a warning
                warnings.simplefilter("ignore")
                msg = solver.step()
        except (ArithmeticError, ValueError) as exc:
            status, t_event = getattr(exc, "status", "diverged"), t_prev
            message = (f"stopped at t = {t_prev:.6g} s: {exc}" if hasattr(exc, "status")
                       else f"right-hand side failed: {exc}")
            break
        n_steps += 1
        if n_steps >= settings.max_steps:
            status, t_event = "solver_failed", float(solver.t)
            message = (f"solver {settings.method}: step limit ({settings.max_steps} steps, simulation.max_steps) "
                       f"reached at t = {solver.t:.6g} s (last step {solver.step_size:.3g} s)")
            break
        stalled = solver.status == "running" and held is None and solver.step_size is not None \
            and solver.step_size < STALL_STEP * max(1.0, abs(solver.t))
        if solver.status == "failed" or stalled:
            progressed = not holds or solver.t > holds[-1][1] + 1e-9
            trapped = _trapped_r(loop, solver.t, solver.y) if held is None and progressed else None
            if stalled and not trapped:
                stalled = False  # a tiny step alone is the solver's business; go on
            if trapped and len(holds) < MAX_HOLDS:  # slide: hold r where it is trapped
                held = float(solver.y[-1])
                holds.append([float(solver.t), math.nan, held])
                nfev_done += solver.nfev
                try:
                    solver = start(rhs_held, solver.t, solver.y)
                except (ArithmeticError, ValueError) as exc:
                    status, t_event, message = "diverged", float(solver.t), f"right-hand side failed: {exc}"
                    break
                continue
            if solver.status == "failed":
                status, message, t_event = "solver_failed", f"solver {settings.method}: {msg}", solver.t
                if trapped:
                    message += f"; {trapped}"
                break
        sol = solver.dense_output()
        if loop.history is not None:
            loop.history.append(t_prev, sol)
        fail = _check(loop, solver.y, settings.divergence_bound, solver.t)
        t_stop = solver.t
        if fail is not None:
            t_stop = _refine(loop, sol, t_prev, solver.t, settings.divergence_bound)
            status, t_event = fail[0], t_stop
            word = "diverged" if fail[0] == "diverged" else "stopped"
            message = f"{word} at t = {t_stop:.6g} s: {fail[1]}"
        j = k
        while j < n_out and t_out[j] <= t_stop + 1e-12 * max(1.0, abs(t_stop)):
            j += 1
        if j > k:
            Y[:, k:j] = sol(t_out[k:j])
            k = j
        if held is not None and status == "completed" and _released(loop, solver.t, solver.y):
            holds[-1][1] = float(solver.t)
            held = None
            nfev_done += solver.nfev
            solver = start(loop.rhs, solver.t, solver.y)
    if held is not None:
        holds[-1][1] = float(t_out[k - 1])
    if holds and status == "completed":
        spans = ", ".join(f"r = {r:.6g} for t in [{a:.4g}, {b:.4g}] s" for a, b, r in holds[:3])
        message += (f"; r held at a path discontinuity (sliding, sigma = 0): {spans}"
                    + (f" and {len(holds) - 3} more" if len(holds) > 3 else ""))
    return t_out[:k], Y[:, :k], status, message, t_event, nfev_done + int(solver.nfev), n_steps


STALL_STEP = 1e-9
"""A step shorter than this (relative to max(1, |t|)) where r is trapped counts as a stall:
LSODA may chatter across the discontinuity with ~1e-12 s steps instead of failing."""
MAX_HOLDS = 1000
"""At most this many slides per run; a solver failure beyond them is reported as such."""
RELEASE_MARGIN = 1e-3
"""A held r moves again once sigma just after it exceeds this (or sigma just before it falls
below minus this): the hysteresis keeps a release from falling straight back into the trap."""


def _released(loop: ClosedLoop, t: float, y: np.ndarray) -> bool:
    """A held r may move again: sigma just after it is > RELEASE_MARGIN, or sigma just before it
    is < -RELEASE_MARGIN."""
    around = _sigma_around(loop, t, y)
    return around is None or around[1] > RELEASE_MARGIN or around[0] < -RELEASE_MARGIN
