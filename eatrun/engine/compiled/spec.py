"""A closed loop as a compiled kernel: its structure (:class:`~eatrun.engine.compiled.generate.KernelKey`)
and its parameter row ``F``, derived from the components' own kernel functions and ``params``.

:func:`kernel_spec` covers every loop whose plant, controller, path and rate law declare kernel
functions (``kernel``, ``actuator_kernel``; every built-in one does, and a plugin written in
that form does too) with the perturbations delta, saturation (with anti-windup),
parameter_mismatch, actuator_lag, delay (read from the DP5 integrator's state history:
:mod:`eatrun.engine.compiled.history`), sensor_noise and wind. It returns None for the rest (the
PF projection, a registered (plugin) perturbation, a plugin controller without ``kernel``), and
callers fall back to the Python right-hand side (single runs) or to the scipy engine run by run
(sweeps). A path whose velocity jumps (the corner path) is covered with the DP5 integrator's hold
of r where the rate law traps it (``KernelKey.slides``); a delay or such a path needs DP5 (not RK4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from eatrun.engine.compiled.generate import (
    F_ATOL,
    F_BOUND,
    F_END_X,
    F_END_Y,
    F_END_Z,
    F_HCAP,
    F_HMAX,
    F_HOLD,
    F_KNOT_T0,
    F_MAXSTEPS,
    F_PATH_END,
    F_PATH_OFFSET,
    F_PATH_W,
    F_RTOL,
    F_SEARCH,
    F_TABLE_H,
    F_TABLE_N,
    F_TABLE_OFFSET,
    F_TABLE_R0,
    F_WIN0,
    F_WIN1,
    I_ALT,
    I_DELAY,
    I_NACT,
    I_NIN,
    I_NY,
    I_PX,
    I_PY,
    I_PZ,
    I_R,
    I_SLIDE,
    I_TD,
    MAX_ACT,
    MAX_IN,
    MAX_RATE_PARAMS,
    N_HEAD,
    N_I,
    N_KNOT_GRIDS,
    KernelKey,
    _ref,
)
from eatrun.engine.compiled.history import capacity
from eatrun.model.paths.extent import COARSE_POINTS, COARSE_STEP, default_path_search, path_end
from eatrun.model.perturbations import InputScale, Saturation
from eatrun.model.tracking import ndeat_sigma, sdeat_sigma, tt_sigma
from eatrun.util.xp import ARRAY

STANDARD_RATES = tuple(_ref(f) for f in (tt_sigma, ndeat_sigma, sdeat_sigma))
"""The rate laws every kernel module carries (a loop's own, e.g. a Section 1 form, is added)."""

DEFAULT_HOLD_TIME = 0.5
"""s: ``metrics.hold_time`` when not given (as :data:`eatrun.analysis.metrics.DEFAULT_HOLD_TIME`)."""

TABLE_SPAN = 2.0
"""The grid-search table of path positions covers r in [r0 - W, r0 + TABLE_SPAN x duration + W]
(beyond it the search evaluates the path); r rarely runs ahead of t by more."""


@dataclass(frozen=True)
class KernelSpec:
    """A loop as a kernel: its structure ``key``, the integrators' structure ints ``I`` and
    the parameter row ``F``, plus what is needed to name the kernel's outputs."""

    key: KernelKey
    I: np.ndarray
    F: np.ndarray
    n_y: int
    actuator_names: tuple[str, ...]
    clipped_signals: tuple[int, ...]
    """Actuator indices whose clipping is counted (limited signals and anti-windup inputs)."""


def structure_ints(key: KernelKey) -> np.ndarray:
    """The ints the integrators read (``I_*`` of :mod:`eatrun.engine.compiled.generate`)."""
    I = np.zeros(N_I, dtype=np.int64)
    I[I_NY], I[I_R] = key.n_y, key.n_y - 1
    I[I_NACT], I[I_NIN] = key.n_act, key.n_in
    I[I_PX], I[I_PY], I[I_ALT], I[I_TD], I[I_PZ] = key.px, key.py, key.alt, key.td, key.pz
    I[I_DELAY] = 1 if key.delay else 0
    I[I_SLIDE] = 1 if key.slides else 0
    return I


def _kernel(obj: Any, name: str = "kernel") -> Any:
    return getattr(type(obj), name, None)


def kernel_spec(loop: Any, divergence_bound: float, rtol: float = 1e-8, atol: float = 1e-10,
                max_step: float | None = None, max_steps: int = 100_000, duration: float = 60.0,
                r0: float = 0.0) -> KernelSpec | None:
    """The kernel of ``loop`` (a :class:`eatrun.model.system.ClosedLoop`), or None if a part of
    it has no kernel form (see the module docstring).

    ``divergence_bound`` (on every state), and for the DP5 scheme ``rtol``, ``atol``,
    ``max_step`` (s, None: none) and ``max_steps`` are as in ``simulation:``; ``duration`` (s)
    and ``r0`` size the path table of the grid-search path error."""
    plant, ctrl, path, rate = loop.plant, loop.controller, loop.path, loop.rate
    spatial = getattr(plant, "path_dims", 2) == 3
    base = path.base if spatial else path  # a 3D plant's Reference3D composes the path, its lift and yaw
    yaw = path.yaw if spatial else None
    fns = (_kernel(plant), _kernel(plant, "actuator_kernel"), _kernel(ctrl), _kernel(base), _kernel(rate))
    if spatial and _kernel(yaw) is None:
        return None
    if any(f is None for f in fns) or getattr(loop, "uses_loop", False):
        return None
    if any(getattr(loop, k, ()) for k in ("custom_actuator", "custom_measurement", "custom_force")):
        return None  # a registered (plugin) perturbation: the generated kernels do not take them yet
    if any(type(w) is not InputScale for w in loop.pre) or any(type(w) is not Saturation for w in loop.sat):
        return None
    names = tuple(plant.actuator_names)
    n_act, n_in, nq = len(names), len(plant.input_names), len(plant.state_names)
    if n_act > MAX_ACT or n_in > MAX_IN or len(loop.sat) > 1 or len(rate.params) > MAX_RATE_PARAMS:
        return None
    rates = tuple(dict.fromkeys([*STANDARD_RATES, _ref(fns[4])]))
    gains = np.ones(n_act)
    for w in loop.pre:
        gains *= np.asarray(w.gains, dtype=float)
    limits: dict[int, tuple[float, float]] = {}
    aw: list[tuple[int, int]] = []
    for w in loop.sat:
        for i, lo, hi in w.limits:
            limits[int(i)] = (float(lo), float(hi))
        for sig, inp, lo, hi in w.anti_windup:
            if int(sig) not in limits or limits[int(sig)] != (float(lo), float(hi)):
                return None
            aw.append((int(sig), int(inp)))
    clipped = list(dict.fromkeys([*limits, *(inp for _, inp in aw)]))
    # The key holds every actuator signal as scaled and limited (gain 1 and +-inf where the
    # scenario has none) and every anti-windup pair the plant declares (switched on in F), so
    # runs that differ only in delta, limits or anti-windup share one compiled module.
    names_index = {n: i for i, n in enumerate(names)}
    aw_pairs = tuple((names_index[sg], names_index[ip]) for sg, ip in getattr(plant, "windup", {}).items()
                     if sg in names_index and ip in names_index)
    if any(pair not in aw_pairs for pair in aw):
        return None
    pos = tuple(plant.state_names.index(n) for n in getattr(plant, "position_names", ("x", "y"))[:3])
    wind = loop.wind
    noise = loop.noise
    lag = loop.lag
    delay = loop.delay
    taus: list[float] = []  # the distinct delays, each with the signals it delays
    groups: list[list[int]] = []
    if delay is not None:
        for i, tau in zip(delay.index, delay.tau):
            if float(tau) not in taus:
                taus.append(float(tau))
                groups.append([])
            groups[taus.index(float(tau))].append(int(i))
    key = KernelKey(
        plant=_ref(fns[0]), actuators=_ref(fns[1]), control=_ref(fns[2]), path=_ref(fns[3]),
        distance=_ref(base.distance_kernel) if getattr(type(base), "distance_kernel", None) is not None else None,
        rates=rates, n_ctrl=len(ctrl.params), n_plant=len(plant.params),
        nq=nq, n_act=n_act, n_in=n_in, scaled=True, limited=tuple(range(n_act)),
        anti_windup=aw_pairs, lag=tuple(lag.index) if lag is not None else (),
        noise=tuple(noise.index) if noise is not None else (),
        wind=(tuple(wind.force_index) or (0, 1, 2)) if wind is not None else (), planar=len(pos) > 1, px=pos[0],
        py=pos[1] if len(pos) > 1 else -1, alt=plant.state_names.index("y") if "y" in plant.state_names else -1,
        td=plant.state_names.index("T_d") if "T_d" in plant.state_names else -1,
        pz=pos[2] if len(pos) > 2 else -1, spatial_path=spatial and getattr(base, "dims", 2) == 3,
        yaw=_ref(_kernel(yaw)) if spatial else None, n_yaw=len(yaw.params) if spatial else 0,
        n_xc=getattr(loop, "n_ctrl", 0), wind_velocity=bool(getattr(plant, "wind_velocity", False)),
        delay=tuple(tuple(g) for g in groups), slides=bool(getattr(type(base), "velocity_jumps", False)))
    o = key.offsets()
    parts: list[float] = [0.0] * o["end"]

    def put(at: int, values: Any) -> None:
        for k, v in enumerate(values):
            parts[at + k] = float(v)

    put(o["ctrl"], ctrl.params)
    put(o["plant"], plant.params)
    put(o["rate"], (float(rates.index(_ref(fns[4]))), *rate.params))
    if key.scaled:
        put(o["gain"], gains)
    put(o["lo"], [limits.get(i, (-math.inf, math.inf))[0] for i in key.limited])
    put(o["hi"], [limits.get(i, (-math.inf, math.inf))[1] for i in key.limited])
    put(o["aw"], [1.0 if pair in aw else 0.0 for pair in key.anti_windup])
    if lag is not None:
        put(o["lag"], lag.tau)
    put(o["delay"], taus)
    if spatial:
        put(o["yaw"], yaw.params)
        put(o["z"], path.z_params)
    if noise is not None:
        parts[o["ptr"]] = float(len(parts))
        parts.extend(float(v) for v in noise.profile.params)
    if wind is not None:
        parts[o["ptr"] + 1] = float(len(parts))
        parts.extend(float(v) for v in wind.params)
    W = default_path_search(base)
    table: list[float] = []
    h = 0.0
    if key.distance is None and math.isfinite(W):
        k = int(min(max(math.ceil(2.0 * W / COARSE_STEP) + 1, COARSE_POINTS[0]), COARSE_POINTS[1]))
        h = 2.0 * W / (k - 1)
        base = r0 - W - h
        n_nodes = int(math.ceil((TABLE_SPAN * duration + 2.0 * W) / h)) + 4
        nodes = base + h * np.arange(n_nodes)
        flat = path.flat(nodes, 0, ARRAY)
        stride = 3 if spatial else 2
        xy = np.empty((n_nodes, stride))
        for c in range(stride):
            xy[:, c] = np.broadcast_to(np.asarray(flat[c][0], dtype=float), nodes.shape)
        table = xy.ravel().tolist()
    head = parts  # header slots are the first N_HEAD entries
    head[F_BOUND] = divergence_bound
    head[F_RTOL], head[F_ATOL] = rtol, atol
    head[F_HMAX] = min([math.inf if max_step is None else max_step, *taus])  # a delay reads only the accepted past
    head[F_HCAP] = capacity(max(taus, default=0.0))
    # The DP5 steps end on the knots of each sampled profile's grid (integrate._next_knot), unless
    # the grid is so dense that its knots alone would take half the step budget: its steps are
    # then free to straddle them, as without the rule (a run never fails for the rule's sake).
    grids = sorted({(float(prof.t0), float(prof.dt)) for prof in (noise.profile if noise is not None else None,
                                                                  getattr(wind, "random", None))
                    if prof is not None and duration / float(prof.dt) <= 0.5 * max_steps})
    if len(grids) > N_KNOT_GRIDS:  # pragma: no cover - two sampled profiles at most today
        raise ValueError(f"{len(grids)} profile grids; the DP5 knot rule takes {N_KNOT_GRIDS}")
    for j, (t0_j, dt_j) in enumerate(grids):
        head[F_KNOT_T0 + 2 * j], head[F_KNOT_T0 + 2 * j + 1] = t0_j, dt_j
    head[F_MAXSTEPS] = max_steps
    head[F_HOLD] = DEFAULT_HOLD_TIME
    head[F_WIN0] = head[F_WIN1] = head[F_SEARCH] = math.nan
    head[F_PATH_W] = W
    end = path_end(path, 3 if spatial else 2)
    head[F_PATH_END], head[F_END_X], head[F_END_Y], head[F_END_Z] = (
        (math.inf, 0.0, 0.0, 0.0) if end is None else (end[0], *end[1], 0.0)[:4])
    if table:
        head[F_TABLE_R0], head[F_TABLE_H], head[F_TABLE_N] = r0 - W - h, h, len(table) // (3 if spatial else 2)
        head[F_TABLE_OFFSET] = float(len(parts))
        parts.extend(table)
    head[F_PATH_OFFSET] = float(len(parts))
    parts.extend(float(v) for v in path.params)
    assert len(head) >= N_HEAD
    return KernelSpec(key=key, I=structure_ints(key), F=np.asarray(parts, dtype=np.float64), n_y=key.n_y,
                      actuator_names=names, clipped_signals=tuple(clipped))


def with_metrics(F: np.ndarray, metrics: Any) -> np.ndarray:
    """A copy of the kernel parameters ``F`` with a scenario's ``metrics`` options (hold_time,
    window, path_search) in their slots (:func:`kernel_spec` puts the defaults there)."""
    F = np.array(F, dtype=np.float64)
    F[F_HOLD] = metrics.hold_time
    F[F_WIN0], F[F_WIN1] = metrics.window if metrics.window is not None else (math.nan, math.nan)
    F[F_SEARCH] = math.nan if metrics.path_search is None else metrics.path_search
    return F
