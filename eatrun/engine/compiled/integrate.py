"""The batch engine's integrators (DP5 with error control, fixed-step RK4) and the metrics
they fold in at the output samples, for every loop.

Compiled once, with explicit signatures: the loop enters as the first-class functions ``ev``
and ``vw`` of its generated module (:mod:`eatrun.engine.compiled.generate`), so these
functions are cached on disk once for every plant, path and perturbation (the first import on
a machine compiles them, about 15 s; later processes load them). :func:`run_rows` integrates
rows of a block, :func:`run_samples` one run keeping its samples.
"""

from __future__ import annotations

import math

import numpy as np

from eatrun.engine.compiled.columns import (
    M_CLIP,
    M_CLIP_ANY,
    M_CONV,
    M_FINAL_ERR,
    M_FINAL_R,
    M_FINAL_RMT,
    M_IAE,
    M_ISE,
    M_LAST_ABOVE,
    M_MAX_ERR,
    M_MAX_TD,
    M_MIN_TD,
    M_MIN_Y,
    M_N_HOLDS,
    M_N_REJECTED,
    M_N_SAMPLES,
    M_N_STEPS,
    M_NFEV,
    M_PEAK_U,
    M_REASON,
    M_SETTLED,
    M_SIG_MAX,
    M_SIG_MIN,
    M_STATUS,
    M_T1PCT,
    M_T_COMPLETE,
    M_T_END,
    M_T_EVENT,
    M_V0,
    M_VF,
    N_M,
    REASON_BOUND,
    REASON_HISTORY,
    REASON_MAX_STEPS,
    REASON_NONFINITE,
    REASON_SINGULAR,
    REASON_STEP_SMALL,
)
from eatrun.engine.compiled.generate import (
    F_ATOL,
    F_BOUND,
    F_HMAX,
    F_HOLD,
    F_KNOT_T0,
    F_MAXSTEPS,
    F_RTOL,
    I_ALT,
    I_DELAY,
    I_NACT,
    I_NIN,
    I_PX,
    I_PY,
    I_PZ,
    I_R,
    I_SLIDE,
    I_TD,
    N_KNOT_GRIDS,
    S_A,
    S_APRE,
    S_RX,
    S_RY,
    S_RZ,
    S_SIGMA,
    S_U,
    S_V,
)
from eatrun.engine.compiled.history import HH_FAIL, dense_value, history_push, history_reset
from eatrun.engine.compiled.jit import njit
from eatrun.engine.compiled.slide import DP5_STALL_STEP, MAX_HOLDS, _first_step, _released, _restart, _trapped
from eatrun.engine.compiled.views import _fold_views

SCHEME_RK4, SCHEME_DP5 = 0, 1
"""Schemes of the batch engine: fixed-step classical RK4 (:func:`_integrate`), or the
Dormand-Prince 5(4) pair with error control and dense output (:func:`_integrate_dp5`)."""
SCHEMES = {"rk4": SCHEME_RK4, "dp5": SCHEME_DP5}

# Dormand-Prince 5(4) (Dormand & Prince 1980), as scipy.integrate.RK45 (tests compare them):
# stage times, Butcher matrix, 5th-order weights, error weights (b - b_hat, incl. the FSAL
# stage) and Shampine's 4th-order dense output (y(t + x h) = y + h K^T P [x, x^2, x^3, x^4]).
DP_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
DP_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]])
DP_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
DP_E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
DP_P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423]])
DP_SAFETY, DP_MIN_FACTOR, DP_MAX_FACTOR = 0.9, 0.2, 10.0
assert not DP_P[1].any()
_P0, _P2, _P3, _P4, _P5, _P6 = (tuple(float(v) for v in DP_P[j]) for j in (0, 2, 3, 4, 5, 6))

DP5_FASTMATH = {"contract", "arcp"}
"""LLVM fast-math flags of the DP5 loop (and the right-hand side inlined into it): fused
multiply-adds, and x / y as x * (1 / y) (a divisor such as m is inverted once). Each result
is within an ulp or two of the strict one, 9 % faster here; no flag that assumes finite
values, so the NaN and bound checks stand. The RK4 loop and the LSODA right-hand side stay
strict, with libm's sin and cos (RK4 matches the C loop of benchmarks/bench_sweep.py to the bit)."""


@njit(cache=True, error_model="numpy", inline="always")
def _bad(y: np.ndarray, bound: float) -> int:
    """0, or why the state is bad (non-finite first). One comparison per state on the good
    path (``not |v| <= bound`` is also true for NaN)."""
    for i in range(y.shape[0]):
        if not abs(y[i]) <= bound:
            for j in range(y.shape[0]):
                if not math.isfinite(y[j]):
                    return REASON_NONFINITE
            return REASON_BOUND
    return 0


@njit(cache=True, error_model="numpy", fastmath=False)
def _sample(t: float, y: np.ndarray, s: np.ndarray, tol: float, I: np.ndarray, F: np.ndarray, M: np.ndarray,
            vw: object) -> None:
    """Fold the sample at time t (state y, signals s of its evaluation) into the running
    metrics M (definitions as :func:`eatrun.analysis.metrics.compute_metrics`: IAE and ISE by
    the trapezoid rule over the samples, convergence time = first sample of the final stretch
    below ``tol``, clipping counted per sample).

    Strict arithmetic (``fastmath=False``, not the DP5 loop's flags it would inherit): where the
    loop's ``ev`` is inlined (:mod:`eatrun.engine.compiled.perloop`), LLVM could otherwise fuse
    ``y - s[S_RX]`` with the multiply in ``ev`` that made the reference position, and the metrics
    would depend on which integrator ran."""
    ex = y[I[I_PX]] - s[S_RX]
    if I[I_PZ] >= 0:
        ey = y[I[I_PY]] - s[S_RY]
        ez = y[I[I_PZ]] - s[S_RZ]
        e = math.sqrt(ex * ex + ey * ey + ez * ez)
    elif I[I_PY] >= 0:
        ey = y[I[I_PY]] - s[S_RY]
        e = math.sqrt(ex * ex + ey * ey)
    else:
        e = abs(ex)
    V, sigma = s[S_V], s[S_SIGMA]
    k = int(M[M_N_SAMPLES])
    _fold_views(t, y, I, F, tol, e, k, M, vw)  # before the previous sample's values are replaced
    if k == 0:
        M[M_V0] = V
        M[M_MAX_ERR] = e
    else:
        h = t - M[M_T_END]
        e_prev = M[M_FINAL_ERR]
        M[M_IAE] += 0.5 * (e_prev + e) * h
        M[M_ISE] += 0.5 * (e_prev * e_prev + e * e) * h
        if e > M[M_MAX_ERR]:
            M[M_MAX_ERR] = e
    if not e < tol:
        M[M_LAST_ABOVE] = k
    elif M[M_LAST_ABOVE] == k - 1:
        M[M_CONV] = t  # first sample of the final stretch below tolerance
    V0 = M[M_V0]
    if V0 > 0.0 and V < 0.01 * V0 and math.isnan(M[M_T1PCT]):
        M[M_T1PCT] = t
    M[M_SIG_MIN] = min(M[M_SIG_MIN], sigma)
    M[M_SIG_MAX] = max(M[M_SIG_MAX], sigma)
    any_clip = False
    for i in range(I[I_NACT]):
        if s[S_APRE + i] != s[S_A + i]:
            M[M_CLIP + i] += 1.0
            any_clip = True
    if any_clip:
        M[M_CLIP_ANY] += 1.0
    for i in range(I[I_NIN]):
        M[M_PEAK_U + i] = max(M[M_PEAK_U + i], abs(s[S_U + i]))
    if I[I_ALT] >= 0:
        M[M_MIN_Y] = min(M[M_MIN_Y], y[I[I_ALT]])
    if I[I_TD] >= 0:
        td = y[I[I_TD]]
        M[M_MAX_TD] = max(M[M_MAX_TD], td)
        M[M_MIN_TD] = min(M[M_MIN_TD], td)
    r = y[I[I_R]]
    M[M_VF] = V
    M[M_FINAL_ERR] = e
    M[M_FINAL_R] = r
    M[M_FINAL_RMT] = r - t
    M[M_T_END] = t
    M[M_N_SAMPLES] = k + 1


@njit(cache=True, error_model="numpy", _nrt=False)
def _integrate(ev: object, vw: object, y: np.ndarray, yt: np.ndarray, dy: np.ndarray, acc: np.ndarray,
               s: np.ndarray, I: np.ndarray, F: np.ndarray, t0: float, dt: float, n_steps: int, sample_every: int,
               tol: float, M: np.ndarray, Ys: np.ndarray, keep: bool, H: np.ndarray) -> None:
    """The fixed-step RK4 loop on caller-owned arrays (y is advanced in place): metrics into
    M, and with ``keep`` every ``sample_every``-th state into the columns of Ys as well (the
    number written is M[M_N_SAMPLES]). ``H``: a state history without steps (a loop with a
    transport delay runs on DP5 only: :func:`eatrun.engine.compiled.batch.run_batch` refuses it here).

    Each step starts with one evaluation at (t, y); it gives the sample's metrics, the
    failure checks and k1. The stages accumulate k1 + 2 k2 + 2 k3 + k4 in that order, so the
    result is the same to the bit as the textbook form (and as the C loop of
    ``benchmarks/bench_sweep.py``).

    Speed: compiled without numba's reference counting (``_nrt=False``: this function
    allocates nothing, and every array it touches is owned by the caller for the whole call).
    With reference counting, each call of ``ev`` would increment and decrement the count of
    each of its array arguments (atomic operations on counts shared by every thread).
    """
    n = y.shape[0]
    bound = F[F_BOUND]
    _init_metrics(M, I)
    history_reset(H, np.inf, y)  # never read: no delay on this scheme
    h2 = 0.5 * dt
    status, t_event, reason = 0, np.nan, 0
    nfev = 0
    for step in range(n_steps + 1):
        t = t0 + step * dt
        reason = _bad(y, bound)
        if reason != 0:
            status, t_event = 1, t
            break
        for i in range(n):
            yt[i] = y[i]
        for stage in range(4):
            ts = t if stage == 0 else (t + dt if stage == 3 else t + h2)
            singular = ev(ts, yt, F, dy, s, H) != 0
            nfev += 1
            if stage == 0:
                if singular:
                    reason = REASON_SINGULAR
                    status, t_event = 1, t
                    break
                if step % sample_every == 0:
                    if keep:
                        k = int(M[M_N_SAMPLES])
                        for i in range(n):
                            Ys[i, k] = y[i]
                    _sample(t, y, s, tol, I, F, M, vw)
                if step == n_steps:
                    break
            _rk4_stage(stage, dt, y, yt, dy, acc)
        if status != 0 or step == n_steps:
            break
        M[M_N_STEPS] += 1.0
    _finish(M, status, t_event, reason, nfev, F[F_HOLD])


@njit(cache=True, error_model="numpy")
def _finish(M: np.ndarray, status: int, t_event: float, reason: int, nfev: int, hold: float) -> None:
    """The end of a run in M: status, event time, reason, calls; no convergence time for a
    failed run or one whose last sample is still above the tolerance; settled when the final
    stretch below the tolerance lasts at least ``hold`` s (metrics.hold_time)."""
    if status != 0 or M[M_LAST_ABOVE] == M[M_N_SAMPLES] - 1:
        M[M_CONV] = np.nan
    t_end = M[M_T_END]
    M[M_SETTLED] = 1.0 if (not math.isnan(M[M_CONV]) and t_end - M[M_CONV] >= hold - 1e-9 * max(1.0, abs(t_end))) \
        else 0.0
    M[M_STATUS] = status
    M[M_T_EVENT] = t_event
    M[M_REASON] = reason
    M[M_NFEV] = nfev


@njit(cache=True, error_model="numpy")
def _init_metrics(M: np.ndarray, I: np.ndarray) -> None:
    for j in range(N_M):
        M[j] = 0.0
    M[M_CONV] = np.nan
    M[M_T1PCT] = np.nan
    M[M_SIG_MIN] = np.inf
    M[M_SIG_MAX] = -np.inf
    M[M_MIN_Y] = np.inf if I[I_ALT] >= 0 else np.nan
    M[M_MAX_TD] = -np.inf if I[I_TD] >= 0 else np.nan
    M[M_MIN_TD] = np.inf if I[I_TD] >= 0 else np.nan
    M[M_LAST_ABOVE] = -1.0
    M[M_T_COMPLETE] = np.nan


@njit(cache=True, error_model="numpy")
def _next_knot(t: float, F: np.ndarray) -> float:
    """The first knot after t of the loop's sampled profiles (F[F_KNOT_T0 + 2 j], spacing
    F[F_KNOT_T0 + 2 j + 1]; spacing 0: no grid), s; inf without any. A profile is linear
    between its knots, so the right-hand side's slope jumps there: a DP5 step that ends on
    each knot never straddles one (no rejected steps shrinking onto the kink)."""
    out = math.inf
    for j in range(N_KNOT_GRIDS):
        dt = F[F_KNOT_T0 + 2 * j + 1]
        if dt > 0.0:
            t0 = F[F_KNOT_T0 + 2 * j]
            k = max(math.floor((t - t0) / dt) + 1.0, 0.0)  # constant before its first sample
            tk = t0 + k * dt
            if tk <= t:  # t on a knot up to rounding
                tk = t0 + (k + 1.0) * dt
            out = min(out, tk)
    return out


@njit(cache=True, error_model="numpy", _nrt=False, fastmath=DP5_FASTMATH)
def _integrate_dp5(ev: object, vw: object, y: np.ndarray, ynew: np.ndarray, yt: np.ndarray, dy: np.ndarray,
                   K: np.ndarray, Q: np.ndarray, s: np.ndarray, I: np.ndarray, F: np.ndarray, t0: float,
                   out_dt: float, n_out: int, tol: float, M: np.ndarray, Ys: np.ndarray, keep: bool,
                   H: np.ndarray) -> None:
    """Dormand-Prince 5(4) with error control on caller-owned arrays (y is advanced in place);
    samples at t0 + k out_dt, k = 0..n_out, from the dense output, each evaluated once for
    the metrics (and kept in Ys with ``keep``).

    Step control as scipy's RK45 (the same algorithm, so the same steps up to rounding):
    error norm rms(h K^T E / (atol + rtol max(|y|, |y_new|))), accept below 1, new step
    h min(10, 0.9 err^-1/5) (not growing right after a rejection), rejection h max(0.2, 0.9
    err^-1/5); first step from Hairer, Norsett & Wanner II.4 (as scipy's select_initial_step).
    A step below 10 ulp of t ends the run (REASON_STEP_SMALL), as do F[F_MAXSTEPS] steps
    (REASON_MAX_STEPS). A non-finite error estimate counts as a rejection, so a step that
    overflows is retried shorter rather than accepted.

    The samples' evaluations do not enter the integration: they give the metrics, and the
    failure checks (non-finite, beyond the bound, singular) at the resolution of the output
    grid, as :func:`eatrun.engine.simulate.simulate` samples them.

    A path whose velocity jumps (``I[I_SLIDE]``, the corner path) gets the scipy engine's hold of
    r (:mod:`eatrun.engine.compiled.slide`): where a step collapses and sigma is > 0 just before r and < 0 just
    after, r' = 0 (sigma = 0 at the samples) until sigma just after r turns positive, each hold
    and release starting the integration again as a new scipy solver would.

    A loop with sampled profiles (sensor noise, random wind: linear between samples) ends a step
    on each of their knots (:func:`_next_knot`) instead of straddling it, where the slope of the
    right-hand side jumps (the step then resumes at the length it wanted before the cut).

    A loop with a transport delay (``I[I_DELAY]``) reads the state history ``H``
    (:mod:`eatrun.engine.compiled.history`): every accepted step is appended to it with its
    dense output before its samples are evaluated; F[F_HMAX] is then at most the shortest
    delay, so a step's stages read only accepted steps. A read the history no longer holds ends
    the run (REASON_HISTORY).
    """
    n = y.shape[0]
    bound = F[F_BOUND]
    rtol, atol, hmax = F[F_RTOL], F[F_ATOL], F[F_HMAX]
    max_steps = F[F_MAXSTEPS]
    _init_metrics(M, I)
    status, t_event, reason = 0, np.nan, 0
    nfev, n_acc, n_rej = 0, 0, 0
    t_end = t0 + n_out * out_dt
    t = t0
    history_reset(H, t0, y)
    delayed = I[I_DELAY] != 0
    knots = _next_knot(t0, F) < math.inf  # the loop has a sampled profile's grid
    # sample 0 and f(t0, y0)
    reason = _bad(y, bound)
    if reason == 0:
        singular = ev(t, y, F, dy, s, H) != 0
        nfev += 1
        if singular:
            reason = REASON_SINGULAR
        else:
            if keep:
                for i in range(n):
                    Ys[i, 0] = y[i]
            _sample(t, y, s, tol, I, F, M, vw)
    if reason != 0:
        status, t_event = 1, t
    k_next = 1
    slide = I[I_SLIDE] != 0
    ir = I[I_R]
    # r is held (sliding at a velocity jump of the path): r' = 0. Set by comparisons, not the
    # literals False/True: numba would compile _first_step and _restart once per literal.
    held = n < 0
    n_holds = 0
    t_moved = -np.inf  # when r was last released
    if status == 0 and n_out > 0:
        for i in range(n):
            K[0, i] = dy[i]
        h_abs = _first_step(ev, t, t_end, y, yt, ynew, dy, K, s, F, H, rtol, atol, hmax, held, ir)
        nfev += 1
        while status == 0:
            min_step = 10.0 * (np.nextafter(t, np.inf) - t)
            if h_abs > hmax:
                h_abs = hmax
            elif h_abs < min_step:
                h_abs = min_step
            rejected = False
            accepted = False
            on_knot = False
            h_want = h_abs
            while not accepted:
                if h_abs < min_step:
                    reason = REASON_STEP_SMALL
                    break
                if n_acc + n_rej >= max_steps:
                    reason = REASON_MAX_STEPS
                    break
                t_new = t + h_abs
                if t_new > t_end:
                    t_new = t_end
                on_knot = False
                if knots:
                    t_knot = _next_knot(t, F)
                    if t_new > t_knot:
                        t_new, on_knot = t_knot, knots
                h = t_new - t
                h_abs = abs(h)
                # stages 2-7 through one call site of the loop's evaluation; the coefficients are
                # written out as compile-time constants
                for st in range(1, 7):
                    if st == 1:
                        for i in range(n):
                            yt[i] = y[i] + h * (0.2 * K[0, i])
                        ts = t + 0.2 * h
                    elif st == 2:
                        for i in range(n):
                            yt[i] = y[i] + h * (3 / 40 * K[0, i] + 9 / 40 * K[1, i])
                        ts = t + 0.3 * h
                    elif st == 3:
                        for i in range(n):
                            yt[i] = y[i] + h * (44 / 45 * K[0, i] - 56 / 15 * K[1, i] + 32 / 9 * K[2, i])
                        ts = t + 0.8 * h
                    elif st == 4:
                        for i in range(n):
                            yt[i] = y[i] + h * (19372 / 6561 * K[0, i] - 25360 / 2187 * K[1, i]
                                                + 64448 / 6561 * K[2, i] - 212 / 729 * K[3, i])
                        ts = t + 8 / 9 * h
                    elif st == 5:
                        for i in range(n):
                            yt[i] = y[i] + h * (9017 / 3168 * K[0, i] - 355 / 33 * K[1, i] + 46732 / 5247 * K[2, i]
                                                + 49 / 176 * K[3, i] - 5103 / 18656 * K[4, i])
                        ts = t + h
                    else:  # the 5th-order solution; its derivative is the FSAL stage
                        for i in range(n):
                            yt[i] = y[i] + h * (35 / 384 * K[0, i] + 500 / 1113 * K[2, i] + 125 / 192 * K[3, i]
                                                - 2187 / 6784 * K[4, i] + 11 / 84 * K[5, i])
                            ynew[i] = yt[i]
                        ts = t + h
                    ev(ts, yt, F, dy, s, H)
                    if held:
                        dy[ir] = 0.0
                    for i in range(n):
                        K[st, i] = dy[i]
                nfev += 6
                if delayed and H[HH_FAIL] != 0.0:
                    reason = REASON_HISTORY
                    break
                err = 0.0
                for i in range(n):
                    e_i = (-71 / 57600 * K[0, i] + 71 / 16695 * K[2, i] - 71 / 1920 * K[3, i]
                           + 17253 / 339200 * K[4, i] - 22 / 525 * K[5, i] + 1 / 40 * dy[i])
                    r = e_i * h / (atol + max(abs(y[i]), abs(ynew[i])) * rtol)
                    err += r * r
                err = math.sqrt(err / n)
                if err < 1.0:
                    if err == 0.0:
                        factor = DP_MAX_FACTOR
                    else:
                        factor = min(DP_MAX_FACTOR, DP_SAFETY * err ** -0.2)
                    if rejected:
                        factor = min(1.0, factor)
                    h_abs *= factor
                    if on_knot and not rejected and h_abs < h_want:  # cut short to a knot: the step it wanted
                        h_abs = h_want
                    accepted = True
                    n_acc += 1
                else:
                    if math.isfinite(err):
                        h_abs *= max(DP_MIN_FACTOR, DP_SAFETY * err ** -0.2)
                    else:
                        h_abs *= DP_MIN_FACTOR
                    rejected = True
                    n_rej += 1
            if not accepted:
                if slide and not held and reason == REASON_STEP_SMALL and t > t_moved + 1e-9 \
                        and n_holds < MAX_HOLDS and _trapped(ev, t, y, yt, F, dy, s, H, ir, n):
                    # the step collapsed where r is trapped at a jump: hold r (Filippov), start again
                    held, n_holds, reason = n > 0, n_holds + 1, 0
                    m, h_abs = _restart(ev, t, t_end, y, yt, ynew, dy, K, s, F, H, rtol, atol, hmax, held, ir)
                    nfev += m
                    continue
                status, t_event = 1, t
                break
            # samples in (t, t_new] from the dense output y + h Q [x, x^2, x^3, x^4], Q = K^T P
            have_q = False
            if delayed:  # the step joins the history before its samples read it
                _dense_q(K, Q, n)
                have_q = True
                history_push(H, t, h, y, Q)
            while k_next <= n_out:
                tk = t0 + k_next * out_dt
                if k_next == n_out:  # the last sample is the end of the last step
                    if t_new < t_end:
                        break
                    tk = t_end
                    for i in range(n):
                        yt[i] = ynew[i]
                else:
                    if tk > t_new:
                        break
                    if not have_q:
                        _dense_q(K, Q, n)
                        have_q = True
                    x = (tk - t) / h
                    for i in range(n):
                        yt[i] = dense_value(y[i], h, x, Q[i, 0], Q[i, 1], Q[i, 2], Q[i, 3])
                reason = _bad(yt, bound)
                if reason != 0:
                    status, t_event = 1, tk
                    break
                singular = ev(tk, yt, F, dy, s, H) != 0
                nfev += 1
                if held:
                    s[S_SIGMA] = 0.0
                if singular or (delayed and H[HH_FAIL] != 0.0):
                    reason = REASON_SINGULAR if singular else REASON_HISTORY
                    status, t_event = 1, tk
                    break
                if keep:
                    for i in range(n):
                        Ys[i, k_next] = yt[i]
                _sample(tk, yt, s, tol, I, F, M, vw)
                k_next += 1
            if status != 0:
                break
            t = t_new
            for i in range(n):
                y[i] = ynew[i]
                K[0, i] = K[6, i]
            if t >= t_end:
                break
            if slide:  # as the scipy engine: hold r where a collapsing step finds it trapped, release it
                if not held and not on_knot and h < DP5_STALL_STEP * max(1.0, abs(t)) and t > t_moved + 1e-9 \
                        and n_holds < MAX_HOLDS \
                        and _trapped(ev, t, y, yt, F, dy, s, H, ir, n):
                    held, n_holds = n > 0, n_holds + 1
                elif held and _released(ev, t, y, yt, F, dy, s, H, ir, n):
                    held, t_moved = n < 0, t
                else:
                    continue
                m, h_abs = _restart(ev, t, t_end, y, yt, ynew, dy, K, s, F, H, rtol, atol, hmax, held, ir)
                nfev += m
    _finish(M, status, t_event, reason, nfev, F[F_HOLD])
    M[M_N_HOLDS] = n_holds
    M[M_N_STEPS] = n_acc
    M[M_N_REJECTED] = n_rej


@njit(cache=True, error_model="numpy", inline="always")
def _dense_q(K: np.ndarray, Q: np.ndarray, n: int) -> None:
    """Q = K^T P: the coefficients of the step's dense output (n x 4), with P's entries as
    compile-time constants (:data:`DP_P`; its row 1 is zero, so K[1] does not enter). The sums
    run in the order of the rows, as the loop over them did: the same values to the bit, 5 %
    less time per quadrotor run than that loop (helper-13, session 8)."""
    for i in range(n):
        k0, k2, k3, k4, k5, k6 = K[0, i], K[2, i], K[3, i], K[4, i], K[5, i], K[6, i]
        Q[i, 0] = k0 * _P0[0] + k2 * _P2[0] + k3 * _P3[0] + k4 * _P4[0] + k5 * _P5[0] + k6 * _P6[0]
        Q[i, 1] = k0 * _P0[1] + k2 * _P2[1] + k3 * _P3[1] + k4 * _P4[1] + k5 * _P5[1] + k6 * _P6[1]
        Q[i, 2] = k0 * _P0[2] + k2 * _P2[2] + k3 * _P3[2] + k4 * _P4[2] + k5 * _P5[2] + k6 * _P6[2]
        Q[i, 3] = k0 * _P0[3] + k2 * _P2[3] + k3 * _P3[3] + k4 * _P4[3] + k5 * _P5[3] + k6 * _P6[3]


@njit(cache=True, error_model="numpy", inline="always")
def _rk4_stage(stage: int, dt: float, y: np.ndarray, yt: np.ndarray, dy: np.ndarray, acc: np.ndarray) -> None:
    """After stage ``stage`` (0-3) of a classical RK4 step with dy = k_(stage+1): accumulate
    k1 + 2 k2 + 2 k3 + k4 in ``acc`` and set ``yt`` to the next stage's state, or (stage 3)
    advance ``y`` by dt / 6 acc."""
    n = y.shape[0]
    if stage == 0:
        h = 0.5 * dt
        for i in range(n):
            acc[i] = dy[i]
            yt[i] = y[i] + h * dy[i]
    elif stage == 1:
        h = 0.5 * dt
        for i in range(n):
            acc[i] = acc[i] + 2.0 * dy[i]
            yt[i] = y[i] + h * dy[i]
    elif stage == 2:
        for i in range(n):
            acc[i] = acc[i] + 2.0 * dy[i]
            yt[i] = y[i] + dt * dy[i]
    else:
        for i in range(n):
            y[i] = y[i] + dt / 6.0 * (acc[i] + dy[i])
