"""Can the PVTOL fly a reference path within its input limits? Nominal inputs from the flat map.

For a path (x(r), y(r)) flown at r = t, the PVTOL's flat map (NOTES section 2, eq. 4) gives the
nominal state and inputs that follow it exactly:

    T     = m sqrt(x''^2 + (y'' + g)^2)                 thrust, N
    theta = atan2(-x'', y'' + g)                        tilt, rad
    T_d   = T + T' / k_t                                thrust command, N
    u1    = T_d',  u2 from [x''''; y''''] = b + M u     (as the controller computes them)

:func:`pvtol_requirements` samples a path densely over [0, duration] and returns the peaks;
:func:`refuse_infeasible_path` is the scenario check: a PVTOL scenario whose path has a finite
duration (``arc``, ``corner``, ``waypoints``) and whose nominal actuator signals leave the
enabled saturation limits is refused with a :class:`~eatrun.errors.ScenarioError` at the path's
``speed`` key, with the largest speed that would fit.

Only the nominal (zero-error) reference is checked: the tracking transient needs more. A
``corner`` path's velocity jumps are impulses the sampled derivatives cannot show (its nominal
thrust is m g on every segment), so it always passes; that is the perturbation it is for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from eatrun.model.paths import PATHS
from eatrun.model.plants.pvtol import PVTOLConfig, flat_to_state, inputs_from_flat_input
from eatrun.util.xp import ARRAY

if TYPE_CHECKING:
    from eatrun.scenario.sections import Scenario
    from eatrun.scenario.yamlio import Locations

SAMPLE_STEP = 1e-3
"""Spacing of the samples in r (unit r) used to find the peaks."""
MIN_SAMPLES, MAX_SAMPLES = 2001, 200_001


@dataclass(frozen=True)
class PVTOLRequirements:
    """Peaks of the nominal state and inputs of a PVTOL flying a path exactly at r = t.

    Attributes
    ----------
    r_end
        The sampled interval is [0, r_end] (unit r, s on the reference).
    peak_thrust, min_thrust
        Largest and smallest thrust T, N.
    peak_tilt
        Largest |theta| = |atan2(-x'', y'' + g)|, rad.
    peak_T_d, min_T_d
        Largest and smallest thrust command T_d = T + T'/k_t, N.
    r_peak_T_d
        r at which T_d is largest (unit r).
    signals
        Range (min, max) of every nominal actuator signal: ``u1`` (N/s), ``T_d`` (N), ``u2``.
    r_of_signal
        For each signal, r of its minimum and of its maximum: ``{name: (r_min, r_max)}`` (unit r).
    """

    r_end: float
    peak_thrust: float
    min_thrust: float
    peak_tilt: float
    peak_T_d: float
    min_T_d: float
    r_peak_T_d: float
    signals: dict[str, tuple[float, float]]
    r_of_signal: dict[str, tuple[float, float]]


def _samples(r_end: float, samples: int | None) -> np.ndarray:
    n = samples if samples is not None else int(min(max(math.ceil(r_end / SAMPLE_STEP) + 1, MIN_SAMPLES),
                                                      MAX_SAMPLES))
    return np.linspace(0.0, r_end, n)


def nominal_signals(X: tuple[Any, ...], Y: tuple[Any, ...], plant: PVTOLConfig) -> dict[str, np.ndarray]:
    """Nominal T, theta and actuator signals (u1, T_d, u2) from flat derivatives 0..4 (arrays).

    Parameters
    ----------
    X, Y
        Derivatives 0..4 of x and y with respect to time (m/s^k), arrays of one shape.
    plant
        PVTOL parameters (m in kg, g in m/s^2, k_t in 1/s, k_s in 1/(kg m), omega_n in 1/s).

    Returns
    -------
    dict
        ``T`` (N), ``theta`` (rad), ``u1`` (N/s), ``T_d`` (N), ``u2`` (-), arrays.
    """
    shape = np.broadcast_shapes(*(np.shape(v) for v in (*X, *Y)))
    zx = tuple(np.broadcast_to(np.asarray(v, dtype=float), shape) for v in X[:4])
    zy = tuple(np.broadcast_to(np.asarray(v, dtype=float), shape) for v in Y[:4])
    q = flat_to_state(zx, zy, plant, ARRAY)
    u1, u2 = inputs_from_flat_input(q, np.broadcast_to(X[4], shape), np.broadcast_to(Y[4], shape), plant, ARRAY)
    return {"T": q[6], "theta": q[4], "u1": np.asarray(u1), "T_d": q[7], "u2": np.asarray(u2)}


def _scaled(X: tuple[Any, ...], Y: tuple[Any, ...], lam: float) -> tuple[tuple[Any, ...], tuple[Any, ...]]:
    """Derivatives of the same path flown lam times as fast: d^k/dt^k scales by lam^k."""
    return tuple(v * lam**k for k, v in enumerate(X)), tuple(v * lam**k for k, v in enumerate(Y))


def pvtol_requirements(path: Any, plant: PVTOLConfig, r_end: float | None = None,
                       samples: int | None = None) -> PVTOLRequirements:
    """Sample ``path`` over [0, r_end] and return the peak nominal thrust, tilt and inputs.

    Parameters
    ----------
    path
        A path object (:mod:`eatrun.model.paths`), flown at r = t.
    plant
        PVTOL parameters.
    r_end
        End of the sampled interval (unit r); default the path's ``duration``.
    samples
        Number of samples; default one per :data:`SAMPLE_STEP`, between 2001 and 200001.

    Returns
    -------
    PVTOLRequirements
    """
    if r_end is None:
        r_end = path.duration
    if r_end is None or not r_end > 0:
        raise ValueError("give r_end: the path has no finite duration")
    r = _samples(r_end, samples)
    X, Y = path.flat(r, 4, ARRAY)
    return _requirements(r, nominal_signals(X, Y, plant))


def _requirements(r: np.ndarray, sig: dict[str, np.ndarray]) -> PVTOLRequirements:
    T_d = sig["T_d"]
    ranges = {n: (float(np.min(sig[n])), float(np.max(sig[n]))) for n in ("u1", "T_d", "u2")}
    where = {n: (float(r[int(np.argmin(sig[n]))]), float(r[int(np.argmax(sig[n]))])) for n in ("u1", "T_d", "u2")}
    return PVTOLRequirements(
        r_end=float(r[-1]), peak_thrust=float(np.max(sig["T"])), min_thrust=float(np.min(sig["T"])),
        peak_tilt=float(np.max(np.abs(sig["theta"]))), peak_T_d=float(np.max(T_d)), min_T_d=float(np.min(T_d)),
        r_peak_T_d=float(r[int(np.argmax(T_d))]), signals=ranges, r_of_signal=where)


def violations(req: PVTOLRequirements, limits: dict[str, tuple[float, float]]) -> list[str]:
    """Names of the nominal actuator signals of ``req`` outside their ``limits`` [lo, hi]."""
    return [n for n, (lo, hi) in limits.items()
            if n in req.signals and (req.signals[n][0] < lo or req.signals[n][1] > hi)]


def max_feasible_scale(path: Any, plant: PVTOLConfig, limits: dict[str, tuple[float, float]],
                       r_end: float | None = None, iterations: int = 40) -> float:
    """Largest lam in [0, 1] such that the path flown lam times as fast keeps every limit.

    Flying the same geometric path at lam times the speed scales the k-th time derivative by
    lam^k, so no new path is built. Returns 0.0 if even hovering (lam -> 0) violates a limit.
    Assumes the violation grows with the speed (bisection).
    """
    r = _samples(r_end if r_end is not None else path.duration, None)
    X, Y = path.flat(r, 4, ARRAY)

    def ok(lam: float) -> bool:
        return not violations(_requirements(r, nominal_signals(*_scaled(X, Y, lam), plant)), limits)

    if ok(1.0):
        return 1.0
    lo, hi = 0.0, 1.0
    if not ok(1e-9):
        return 0.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


_UNITS = {"T_d": "N", "u1": "N/s", "u2": ""}
_WHAT = {"T_d": "thrust command T_d", "u1": "thrust-command rate u1", "u2": "stabilator input u2"}


def refuse_infeasible_path(s: Scenario, locs: Locations) -> None:
    """Refuse a PVTOL scenario whose finite-duration path needs inputs beyond the saturation limits.

    Checks every saturated actuator signal (``perturbations.saturation.limits``, when enabled)
    against the path's nominal signals over [0, duration]; paths without a finite ``duration``
    (sine, circle, line, lemniscate) and other plants are not checked.

    Raises
    ------
    ScenarioError
        At ``path.speed`` (or ``path``), naming the peak required signal, its limit and the
        largest speed that keeps every signal inside.
    """
    sat = s.perturbations.saturation
    if s.plant.type != "pvtol" or not sat.enabled or not sat.limits:
        return
    path = PATHS.get(s.path.type)(s.path)
    duration = getattr(path, "duration", None)
    if duration is None or not duration > 0:
        return
    limits = {n: (float(lo), float(hi)) for n, (lo, hi) in sat.limits.items()}
    req = pvtol_requirements(path, s.plant)
    bad = violations(req, limits)
    if not bad:
        return
    name = bad[0]
    lo, hi = limits[name]
    vmin, vmax = req.signals[name]
    unit = _UNITS.get(name, "")
    above = vmax > hi
    value, r_at = (vmax, req.r_of_signal[name][1]) if above else (vmin, req.r_of_signal[name][0])
    u = f" {unit}" if unit else ""
    what = _WHAT.get(name, name)
    message = (f"the path needs {f'a peak {what} of' if above else f'a {what} down to'} {value:.4g}{u} "
               f"at r = {r_at:.3g} s "
               f"(peak thrust T = {req.peak_thrust:.4g} N, peak tilt {math.degrees(req.peak_tilt):.3g} deg), "
               f"{'above' if above else 'below'} its saturation limit {hi if above else lo:g}{u} "
               f"(perturbations.saturation.limits.{name}: [{lo:g}, {hi:g}])")
    speed = getattr(s.path, "speed", None)
    key: tuple[str, ...] = ("path", "speed") if speed is not None else ("path",)
    lam = max_feasible_scale(path, s.plant, limits, duration)
    if lam <= 0.0:
        allowed = f"no speed: even hovering violates {name}'s limits (m g = {s.plant.m * s.plant.g:.4g} N)"
    elif speed is not None:
        allowed = f"a lower speed: at most about {0.98 * lam * speed:.3g} m/s (now {speed:g})"
    else:
        allowed = f"a path at most {0.98 * lam:.3g} times as fast"
    raise locs.error(key, message, allowed)


__all__ = ["PVTOLRequirements", "max_feasible_scale", "nominal_signals", "pvtol_requirements",
           "refuse_infeasible_path", "violations"]
