"""Can the plant fly the reference path over the run? Nominal inputs from the flat map, and
the reference's own regularity.

For a path (x(r), y(r)) flown at r = t, the PVTOL's flat map (NOTES section 2, eq. 4) gives the
nominal state and inputs that follow it exactly:

    T     = m sqrt(x''^2 + (y'' + g)^2)                 thrust, N
    theta = atan2(-x'', y'' + g)                        tilt, rad
    T_d   = T + T' / k_t                                thrust command, N
    u1    = T_d',  u2 from [x; y] = b + M u     (as the controller computes them)

:func:`pvtol_requirements` samples a path densely and returns the peaks;
:func:`refuse_infeasible_path` is the scenario check: a PVTOL scenario whose nominal actuator
signals leave the enabled saturation limits anywhere on the run's horizon (r from ``initial.r0``
to ``initial.r0 + simulation.duration``, any path type) is refused with a
:class:`~eatrun.errors.ScenarioError` at the key that sets the path's pace (``speed``,
``omega``, ``period``) with the largest (smallest) value that would fit.
:func:`check_reference` holds the checks that do not depend on the limits: the unicycle's
reference speed must stay above :data:`MIN_REFERENCE_SPEED` (its heading reference
atan2(y', x') is undefined where the path stops), and PF's search half-width
``tracking.pf_window`` must stay below half the period of a closed path.

Only the nominal (zero-error) reference is checked: the tracking transient needs more (a TT
transient that saturates is allowed). A ``corner`` path's velocity jumps are impulses the
sampled derivatives cannot show (its nominal thrust is m g on every segment), so it always
passes; that is the perturbation it is for.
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
MIN_REFERENCE_SPEED = 1e-3
"""Slowest reference speed |p'(r)| a unicycle run accepts over its horizon, m/s: its heading
reference atan2(y', x') and turn rate (x' y'' - y' x'') / |p'|^2 are undefined where the path stops."""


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


def _samples(r_end: float, samples: int | None, r_start: float = 0.0) -> np.ndarray:
    span = r_end - r_start
    n = samples if samples is not None else int(min(max(math.ceil(span / SAMPLE_STEP) + 1, MIN_SAMPLES),
                                                      MAX_SAMPLES))
    return np.linspace(r_start, r_end, n)


def horizon(s: Scenario) -> tuple[float, float]:
    """The r interval the nominal reference covers in the run (flown at r = t from r0), unit r."""
    return float(s.initial.r0), float(s.initial.r0 + s.simulation.duration)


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
                       samples: int | None = None, r_start: float = 0.0) -> PVTOLRequirements:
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
    r_start
        Start of the sampled interval (unit r).

    Returns
    -------
    PVTOLRequirements
    """
    if r_end is None:
        r_end = path.duration
    if r_end is None or not r_end > r_start:
        raise ValueError("give r_end: the path has no finite duration")
    r = _samples(r_end, samples, r_start)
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
                       r_end: float | None = None, iterations: int = 40, r_start: float = 0.0) -> float:
    """Largest lam in [0, 1] such that the path flown lam times as fast keeps every limit.

    Flying the same geometric path at lam times the speed scales the k-th time derivative by
    lam^k, so no new path is built (the samples stay those of [r_start, r_end]). Returns 0.0 if
    even hovering (lam -> 0) violates a limit. Assumes the violation grows with the speed
    (bisection).
    """
    r = _samples(r_end if r_end is not None else path.duration, None, r_start)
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


_PACE = {"speed": ("at most", 1, "m/s"), "omega": ("at most", 1, "rad/s"), "period": ("at least", -1, "s")}
"""Path keys that set how fast the path is flown: (bound, power of the time scale, unit)."""


class _Verdict:
    """Stands in for :class:`~eatrun.scenario.yamlio.Locations`: its "errors" are the plain
    (key, message, allowed) of a verdict, which :func:`_cached` keeps and replays at the real
    locations."""

    def error(self, key: tuple[str, ...], message: str, allowed: str | None = None) -> _Refusal:
        return _Refusal(key, message, allowed)


class _Refusal(Exception):
    def __init__(self, key: tuple[str, ...], message: str, allowed: str | None) -> None:
        super().__init__(message)
        self.key, self.message, self.allowed = key, message, allowed


_CACHE: dict[tuple[str, str], tuple[tuple[str, ...], str, str | None] | None] = {}
"""(check, the scenario values it reads as JSON) -> its verdict: a sweep checks each distinct
path, plant and horizon once, not once per run."""


def _cached(name: str, s: Scenario, reads: dict[str, Any], check: Any) -> tuple[tuple[str, ...], str,
                                                                                   str | None] | None:
    """The verdict of ``check(s, locs)`` (None, or the refusal's (key, message, allowed)),
    computed once per distinct value of what it ``reads`` of the scenario (a pydantic
    ``include``) and of the horizon."""
    key = (name, s.model_dump_json(include=reads) + repr(horizon(s)))
    if key not in _CACHE:
        if len(_CACHE) > 1024:
            _CACHE.clear()
        try:
            out = check(s, _Verdict())
            verdict = (out.key, out.message, out.allowed) if isinstance(out, _Refusal) else None
        except _Refusal as exc:
            verdict = (exc.key, exc.message, exc.allowed)
        _CACHE[key] = verdict
    return _CACHE[key]


def refuse_infeasible_path(s: Scenario, locs: Locations) -> None:
    """:func:`_refuse_infeasible_path`, computed once per path, plant, limits and horizon."""
    verdict = _cached("pvtol", s, {"plant": True, "path": True, "perturbations": {"saturation"}},
                      _refuse_infeasible_path)
    if verdict is not None:
        raise locs.error(*verdict)


def _refuse_infeasible_path(s: Scenario, locs: Any) -> None:
    """Refuse a PVTOL scenario whose path needs nominal inputs beyond the saturation limits.

    Checks every saturated actuator signal (``perturbations.saturation.limits``, when enabled and
    ``require_feasible``) against the path's nominal signals over the run's horizon
    (:func:`horizon`), for every path type; other plants are not checked.

    Raises
    ------
    ScenarioError
        At the path key that sets its pace (``path.speed``, ``path.omega`` or ``path.period``;
        ``path`` for a path without one), naming the peak required signal, its limit and the
        largest speed (smallest period) that keeps every signal inside.
    """
    sat = s.perturbations.saturation
    if s.plant.type == "quadrotor" and sat.require_feasible:
        # here, not at the top: only a quadrotor scenario imports the quadrotor's modules
        from eatrun.scenario.quadrotor_feasibility import refuse_infeasible_quadrotor

        r0, r1 = horizon(s)
        refuse_infeasible_quadrotor(s, locs, _samples(r1, None, r0))
        return
    if s.plant.type != "pvtol" or not sat.enabled or not sat.limits or not sat.require_feasible:
        return
    path = PATHS.get(s.path.type)(s.path)
    r0, r1 = horizon(s)
    limits = {n: (float(lo), float(hi)) for n, (lo, hi) in sat.limits.items()}
    req = pvtol_requirements(path, s.plant, r1, r_start=r0)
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
    pace = next((k for k in _PACE if getattr(s.path, k, None) is not None), None)
    key: tuple[str, ...] = ("path", pace) if pace is not None else ("path",)
    lam = max_feasible_scale(path, s.plant, limits, r1, r_start=r0)
    if lam <= 0.0:
        allowed = f"no speed: even hovering violates {name}'s limits (m g = {s.plant.m * s.plant.g:.4g} N)"
    elif pace is not None:
        bound, power, unit_p = _PACE[pace]
        now = float(getattr(s.path, pace))
        best = now * (0.98 * lam) ** power
        word = "a lower" if power > 0 else "a longer"
        allowed = f"{word} {pace}: {bound} about {best:.3g} {unit_p} (now {now:g})"
    else:
        allowed = f"a path at most {0.98 * lam:.3g} times as fast"
    allowed += " (or perturbations.saturation.require_feasible: false, to study a reference beyond the limits)"
    raise locs.error(key, message, allowed)


def _first_below(r: np.ndarray, speed: np.ndarray, floor: float) -> tuple[float, float] | None:
    """(first r where speed < floor, the speed there), or None."""
    low = np.flatnonzero(~(speed >= floor))
    return None if low.size == 0 else (float(r[low[0]]), float(speed[low[0]]))


def check_reference(s: Scenario, locs: Locations, found: Any = None) -> None:
    """The reference's own checks over the run's horizon, each error to ``found`` (or raised):

    - unicycle: the reference speed |p'(r)| stays above :data:`MIN_REFERENCE_SPEED`, refused at
      the key that makes the path stop (``path.start_velocity`` / ``path.end_velocity`` of
      waypoints, ``path.velocity`` of a line, ``path.type`` of a sine, which reverses);
    - PF (``tracking.method: pf``): ``tracking.pf_window`` below half the period of a closed path
      (circle, arc's circle, lemniscate, sine), where the search [r - w, r + w] would span a loop.
    """
    errors = []
    if s.plant.type == "unicycle":
        verdict = _cached("speed", s, {"path": True}, _speed_floor)
        if verdict is not None:
            errors.append(locs.error(*verdict))
    if s.tracking.method == "pf":
        e = _pf_window(s, locs)
        if e is not None:
            errors.append(e)
    if found is not None:
        for e in errors:
            found.add(e)
    elif errors:
        raise errors[0]


def _speed_floor(s: Scenario, locs: Any) -> Any:
    path = PATHS.get(s.path.type)(s.path)
    r0, r1 = horizon(s)
    r = _samples(r1, None, r0)
    X, Y = path.flat(r, 1, ARRAY)
    speed = np.hypot(np.broadcast_to(X[1], r.shape), np.broadcast_to(Y[1], r.shape))
    hit = _first_below(r, speed, MIN_REFERENCE_SPEED)
    if hit is None:
        return None
    r_at, v_at = hit
    c = s.path
    why = (f"the reference stops: its speed |p'| is {v_at:.3g} m/s at r = {r_at:.4g} s, below "
           f"{MIN_REFERENCE_SPEED:g} m/s (the unicycle's heading reference atan2(y', x') is undefined "
           "where the path stops)")
    if s.path.type == "waypoints":
        duration = path.duration
        at_end = r_at > 0.5 * duration
        if at_end and math.hypot(*c.end_velocity) < MIN_REFERENCE_SPEED:
            return locs.error(("path", "end_velocity"), why + f"; the mission ends at r = {duration:.4g} s",
                              "a non-zero end velocity [vx, vy] (m/s, along the last leg), or a "
                              f"simulation.duration that ends before the speed drops (r < {r_at:.4g} s)")
        if not at_end and math.hypot(*c.start_velocity) < MIN_REFERENCE_SPEED:
            return locs.error(("path", "start_velocity"), why + "; the mission starts at rest",
                              "a non-zero start velocity [vx, vy] (m/s, along the first leg)")
        return locs.error(("path",), why, "waypoints whose reference never slows to a stop (a larger speed, "
                          "fewer sharp turns)")
    if s.path.type == "line":
        return locs.error(("path", "velocity"), why, "a non-zero velocity [vx, vy]")
    if s.path.type == "sine":
        return locs.error(("path", "type"), why + f"; the sine reference reverses every {math.pi / c.omega:.4g} s",
                          "a path that never stops: circle, arc, lemniscate, line, waypoints with non-zero "
                          "start and end velocities")
    return locs.error(("path",), why, "a path that never stops")


def closed_period(s: Scenario) -> tuple[float, str] | None:
    """(period in r, how it follows from the path) of a closed path, or None for an open one."""
    c = s.path
    if s.path.type in ("circle", "arc"):
        return 2 * math.pi * c.radius / c.speed, "2 pi radius / speed"
    if s.path.type == "lemniscate":
        return float(c.period), "path.period"
    if s.path.type == "sine":
        return 2 * math.pi / c.omega, "2 pi / omega"
    return None


def _pf_window(s: Scenario, locs: Locations) -> Any:
    closed = closed_period(s)
    if closed is None:
        return None
    period, how = closed
    w = s.tracking.pf_window
    if w < 0.5 * period:
        return None
    return locs.error(("tracking", "pf_window"),
                      f"{w:g} s is at least half the period {period:.4g} s of the {s.path.type} path ({how}): the "
                      "local search [r - pf_window, r + pf_window] then spans a whole loop, where the projection "
                      "is not unique", f"a number < {0.5 * period:.4g} s")


__all__ = ["MIN_REFERENCE_SPEED", "PVTOLRequirements", "check_reference", "closed_period", "horizon",
           "max_feasible_scale", "nominal_signals", "pvtol_requirements", "refuse_infeasible_path", "violations"]
