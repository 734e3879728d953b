"""Summary metrics of a run, computed once here from a :class:`SimulationResult`.

Every table, CSV, MCAP ``/metrics`` message and report uses :func:`compute_metrics`.
Definitions (units in brackets; "error" is the position-error norm ||p - p_des(r)||, m):

- ``iae`` [m s]: integral of the error over the run (trapezoid rule on the samples).
- ``ise`` [m^2 s]: integral of the squared error.
- ``max_error``, ``final_error`` [m]: largest and last error.
- ``convergence_time`` [s]: first time after which the error stays below ``metrics.tolerance``
  until the end; null if the last sample is not below it or the run did not complete.
- ``V_initial``, ``V_final`` [V's units]: the controller's Lyapunov function at the first and last
  samples; ``time_to_1pct_V`` [s]: first time V < 0.01 V(0) (null if never or V(0) = 0).
- ``final_r`` [s of reference], ``final_r_minus_t`` [s], ``sigma_min``, ``sigma_max`` [-].
- ``saturation_time`` [s]: time during which any saturated signal is being clipped (samples
  clipped x output_dt); ``saturation_time_by_signal`` per signal.
- ``peak_inputs``: max |u| of each demanded input, before any perturbation.
- Plants with y: ``min_y`` [m]; PVTOL: ``max_T_d``, ``min_T_d`` [N] (the commanded-thrust state).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from eatrun.engine.simulate import SimulationResult


def _f(x: Any) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def position_error(res: SimulationResult) -> dict[str, np.ndarray]:
    """e_x, e_y, ... = position minus the reference position at r, over the samples."""
    names = res.loop.plant.position_names
    flat = res.signals.ref
    out = {}
    for k, name in enumerate(names):
        q = res.signals.q[res.loop.plant.state_names.index(name)]
        out[f"e_{name}"] = np.asarray(q - flat[k][0], dtype=float) * np.ones_like(res.t)
    return out


def clipped_mask(res: SimulationResult) -> dict[str, np.ndarray]:
    """Per saturated actuator signal, True where the applied value differs from the demanded one."""
    out = {}
    names = res.loop.plant.actuator_names
    for w in res.loop.sat:
        for i, _, _ in w.limits:
            pre = np.broadcast_to(res.signals.a_pre[i], res.t.shape)
            app = np.broadcast_to(res.signals.a[i], res.t.shape)
            out[names[i]] = pre != app
        for _, j, _, _ in w.anti_windup:
            pre = np.broadcast_to(res.signals.a_pre[j], res.t.shape)
            app = np.broadcast_to(res.signals.a[j], res.t.shape)
            out[names[j]] = out.get(names[j], np.zeros(res.t.shape, bool)) | (pre != app)
    return out


def compute_metrics(res: SimulationResult, tolerance: float) -> dict[str, Any]:
    t = res.t
    errs = position_error(res)
    e = np.sqrt(sum(v * v for v in errs.values()))
    V = np.broadcast_to(np.asarray(res.signals.V, float), t.shape)
    sigma = np.broadcast_to(np.asarray(res.signals.sigma, float), t.shape)
    r = res.y[-1]
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    m: dict[str, Any] = {
        "status": res.status,
        "message": res.message,
        "t_end": _f(t[-1]),
        "t_event": res.t_event,
        "iae": _f(np.trapezoid(e, t)) if len(t) > 1 else 0.0,
        "ise": _f(np.trapezoid(e * e, t)) if len(t) > 1 else 0.0,
        "max_error": _f(np.max(e)),
        "final_error": _f(e[-1]),
    }
    above = np.nonzero(~(e < tolerance))[0]
    if res.status != "completed" or (len(above) and above[-1] == len(t) - 1):
        conv = None
    else:
        conv = float(t[above[-1] + 1]) if len(above) else float(t[0])
    m["convergence_time"] = conv
    m["V_initial"] = _f(V[0])
    m["V_final"] = _f(V[-1])
    below = np.nonzero(V < 0.01 * V[0])[0] if V[0] > 0 else np.array([], int)
    m["time_to_1pct_V"] = float(t[below[0]]) if len(below) else None
    m["final_r"] = _f(r[-1])
    m["final_r_minus_t"] = _f(r[-1] - t[-1])
    m["sigma_min"] = _f(np.min(sigma))
    m["sigma_max"] = _f(np.max(sigma))
    clipped = clipped_mask(res)
    any_clip = np.zeros(t.shape, bool)
    for v in clipped.values():
        any_clip |= v
    m["saturation_time"] = float(np.count_nonzero(any_clip) * dt)
    m["saturation_time_by_signal"] = {k: float(np.count_nonzero(v) * dt) for k, v in clipped.items()}
    m["peak_inputs"] = {n: _f(np.max(np.abs(np.broadcast_to(u, t.shape))))
                        for n, u in zip(res.loop.plant.input_names, res.signals.u)}
    names = res.loop.plant.state_names
    if "y" in names:
        m["min_y"] = _f(np.min(res.y[names.index("y")]))
    if "T_d" in names:
        m["max_T_d"] = _f(np.max(res.y[names.index("T_d")]))
        m["min_T_d"] = _f(np.min(res.y[names.index("T_d")]))
    m["nfev"] = res.nfev
    m["n_steps"] = res.n_steps
    return m
