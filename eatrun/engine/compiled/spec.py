"""Compiled (numba) kernels of the closed loop: the engine behind sweeps and ``engine: compiled``.

The reference implementation of every model is the namespace-generic Python code in
:mod:`eatrun.model.plants`, :mod:`eatrun.model.paths`, :mod:`eatrun.model.tracking` and
:mod:`eatrun.model.perturbations`. This module is a second, independent implementation of the same
equations for the combinations that sweeps run thousands of times, compiled with numba and
cached on disk (``cache=True``: the first use compiles for a few seconds, later processes load
the machine code). Tests hold it against the reference to 1e-12 (right-hand side) and 1e-5 m
(whole Table 1 runs).

Covered: plants ``integrator`` (controller ``proportional``) and ``pvtol`` (``flat_linear``);
paths ``sine``, ``circle``, ``line``; methods ``tt``, ``ndeat``, ``sdeat`` in the Lyapunov form;
perturbations ``delta`` and ``saturation`` (with anti-windup). :func:`kernel_spec` returns None
for anything else, and callers fall back to the Python right-hand side (single runs) or to the
scipy engine run by run (sweeps, :mod:`eatrun.sweeps`).

A loop is described by two arrays: ``I`` (int64 codes and counts) and ``F`` (float64
parameters at the fixed offsets below), so one compiled function serves every scenario and
the parameters of a sweep can differ run by run (``F`` per run).

Batch engine (:func:`run_batch`, numba threads over runs, metrics folded in on the fly at the
output samples): ``SCHEME_DP5`` is the Dormand-Prince 5(4) pair with scipy RK45's step control
at ``F[F_RTOL]`` / ``F[F_ATOL]``, the samples taken from its dense output (for a 7.5 s Table 1
PVTOL run: ~8,600 right-hand-side calls for the steps plus one per sample, 1.9 ms);
``SCHEME_RK4`` is classical RK4 at a fixed step (4 calls per step, ~3.5 ms). Speed notes for
whoever changes this file: the right-hand side is inlined (``inline="always"``) at one call
site per loop (two in DP5: stages, samples), because every inlined copy adds seconds of compile
time (eight copies took the first compile to 160 s); the loops are compiled without reference
counting (``_nrt=False``); the DP5 loop takes sin and cos from the inlined :func:`_sincos`
(14 % faster than two libm calls per angle, which make every live register be saved; it adds
about 10 s to the first compile); a single evaluation site for stages and samples compiles as
fast as before but runs 9 % slower; a hand-unrolled interpolation and cheaper bookkeeping gave
nothing; ``fastmath`` flags beyond contraction and reciprocal division gave nothing more, and
those that assume finite values would break the NaN checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

# I: codes and counts
I_PLANT, I_PATH, I_METHOD, I_NQ, I_NACT, I_NAW, I_NIN = 0, 1, 2, 3, 4, 5, 6
N_I = 7
PLANT_INTEGRATOR, PLANT_PVTOL = 0, 1
PATH_SINE, PATH_CIRCLE, PATH_LINE = 0, 1, 2
METHOD_TT, METHOD_NDEAT, METHOD_SDEAT = 0, 1, 2

# F: parameter offsets
F_PATH = 0          # 8 slots
F_CTRL = 8          # 26 slots: m, g, k_t, k_s, omega_n^2, K0..K3, P (16, row-major), thrust_min
                    # (the controller's model of the plant) | integrator: k_p
F_PLANT = 34        # 5 slots: m, g, omega_n^2, k_s, k_t (the true plant)
F_METHOD = 39       # k_sigma, a_rt
F_GAIN = 41         # 4 slots: 1 + delta per actuator signal
F_LO = 45           # 4 slots: lower limit per actuator signal (-inf: none)
F_HI = 49           # 4 slots: upper limit per actuator signal (+inf: none)
F_AW = 53           # 2 pairs x 4: (signal index, input index, lo, hi)
F_BOUND = 61        # divergence bound on |y|
F_RTOL, F_ATOL = 62, 63   # DP5: relative and absolute tolerance
F_HMAX = 64         # DP5: largest step, s (inf: none)
F_MAXSTEPS = 65     # DP5: accepted + rejected steps after which the run ends (reason REASON_MAX_STEPS)
F_HOLD = 66         # metrics.hold_time, s (settled)
F_WIN0, F_WIN1 = 67, 68   # metrics.window [t0, t1], s (NaN: none)
F_SEARCH = 69       # metrics.path_search, units of r (NaN: F_PATH_W)
F_PATH_W = 70       # the path's default closest-point half-width (eatrun.model.paths.default_path_search)
F_PATH_END = 71     # the path's end (duration), units of r (inf: none)
F_END_X, F_END_Y = 72, 73  # its end point, m
N_F = 74
MAX_ACT = 4
DEFAULT_HOLD_TIME = 0.5
"""s: ``metrics.hold_time`` when not given (as :data:`eatrun.analysis.metrics.DEFAULT_HOLD_TIME`)."""


@dataclass(frozen=True)
class KernelSpec:
    """A loop as kernel arrays, plus what is needed to name the kernel's outputs."""

    I: np.ndarray
    F: np.ndarray
    n_y: int
    actuator_names: tuple[str, ...]
    clipped_signals: tuple[int, ...]
    """Actuator indices whose clipping is counted (limited signals and anti-windup inputs)."""


def kernel_spec(loop: Any, divergence_bound: float, rtol: float = 1e-8, atol: float = 1e-10,
                max_step: float | None = None, max_steps: int = 100_000) -> KernelSpec | None:
    """The kernel arrays of ``loop`` (a :class:`eatrun.model.system.ClosedLoop`), or None if the
    loop uses a model, path, method or perturbation the kernels do not cover.

    ``divergence_bound`` (on every state), and for the DP5 scheme ``rtol``, ``atol``,
    ``max_step`` (s, None: none) and ``max_steps`` are as in ``simulation:``."""
    from eatrun.model.paths.analytic import CirclePath, LinePath, SinePath
    from eatrun.model.perturbations import InputScale, Saturation
    from eatrun.model.plants.integrator import IntegratorPlant, ProportionalController
    from eatrun.model.plants.pvtol import FlatLinearController, PVTOLPlant
    from eatrun.model.tracking import NDEAT, SDEAT, TT

    if not getattr(loop, "plain", True):  # actuator lag, delay, sensor noise or wind
        return None
    I = np.zeros(N_I, dtype=np.int64)
    F = np.zeros(N_F, dtype=np.float64)
    plant, ctrl, path, rate = loop.plant, loop.controller, loop.path, loop.rate
    if type(plant) is PVTOLPlant and type(ctrl) is FlatLinearController:
        I[I_PLANT] = PLANT_PVTOL
        F[F_CTRL:F_CTRL + 26] = ctrl.params  # m, g, k_t, k_s, omega_n^2, K_o, P_o (row-major), thrust_min
        F[F_PLANT:F_PLANT + 5] = plant.params  # m, g, omega_n^2, k_s, k_t
    elif type(plant) is IntegratorPlant and type(ctrl) is ProportionalController and ctrl.e_rt_gain is None:
        I[I_PLANT] = PLANT_INTEGRATOR
        F[F_CTRL] = ctrl.config.k_p
    else:
        return None
    c = path.config
    if type(path) is SinePath:
        I[I_PATH] = PATH_SINE
        F[F_PATH:F_PATH + 5] = (c.amplitude, c.omega, c.offset[0], c.offset[1], 0.0 if c.axis == "x" else 1.0)
    elif type(path) is CirclePath:
        I[I_PATH] = PATH_CIRCLE
        w = (c.speed / c.radius) * (1.0 if c.direction == "ccw" else -1.0)
        F[F_PATH:F_PATH + 5] = (c.center[0], c.center[1], c.radius, w, c.start_angle)
    elif type(path) is LinePath:
        I[I_PATH] = PATH_LINE
        F[F_PATH:F_PATH + 4] = (c.start[0], c.start[1], c.velocity[0], c.velocity[1])
    else:
        return None
    if type(rate) is TT:
        I[I_METHOD] = METHOD_TT
    elif type(rate) is NDEAT:
        I[I_METHOD] = METHOD_NDEAT
    elif type(rate) is SDEAT:
        I[I_METHOD] = METHOD_SDEAT
    else:
        return None
    F[F_METHOD:F_METHOD + 2] = (rate.k_sigma, rate.a_rt)
    n_act = len(plant.actuator_names)
    if n_act > MAX_ACT:
        return None
    I[I_NQ] = len(plant.state_names)
    I[I_NACT] = n_act
    I[I_NIN] = len(plant.input_names)
    F[F_GAIN:F_GAIN + MAX_ACT] = 1.0
    F[F_LO:F_LO + MAX_ACT] = -math.inf
    F[F_HI:F_HI + MAX_ACT] = math.inf
    clipped: list[int] = []
    for w in loop.pre:
        if type(w) is not InputScale:
            return None
        F[F_GAIN:F_GAIN + n_act] *= np.asarray(w.gains, dtype=float)
    for w in loop.sat:
        if type(w) is not Saturation or len(w.anti_windup) > 2:
            return None
        for i, lo, hi in w.limits:
            F[F_LO + i], F[F_HI + i] = lo, hi
            clipped.append(i)
        for k, (sig, inp, lo, hi) in enumerate(w.anti_windup):
            F[F_AW + 4 * k:F_AW + 4 * k + 4] = (sig, inp, lo, hi)
            clipped.append(inp)
        I[I_NAW] = len(w.anti_windup)
    if len(loop.sat) > 1:
        return None
    from eatrun.model.paths.extent import default_path_search, path_end

    F[F_HOLD] = DEFAULT_HOLD_TIME
    F[F_WIN0] = F[F_WIN1] = F[F_SEARCH] = math.nan
    F[F_PATH_W] = default_path_search(path)
    end = path_end(path, 2)
    F[F_PATH_END], F[F_END_X], F[F_END_Y] = (math.inf, 0.0, 0.0) if end is None else (end[0], *end[1])
    F[F_BOUND] = divergence_bound
    F[F_RTOL], F[F_ATOL] = rtol, atol
    F[F_HMAX] = math.inf if max_step is None else max_step
    F[F_MAXSTEPS] = max_steps
    return KernelSpec(I=I, F=F, n_y=len(plant.state_names) + 1, actuator_names=tuple(plant.actuator_names),
                      clipped_signals=tuple(dict.fromkeys(clipped)))


def with_metrics(F: np.ndarray, metrics: Any) -> np.ndarray:
    """A copy of the kernel parameters ``F`` with a scenario's ``metrics`` options (hold_time,
    window, path_search) in their slots (:func:`kernel_spec` puts the defaults there)."""
    F = np.array(F, dtype=np.float64)
    F[F_HOLD] = metrics.hold_time
    F[F_WIN0], F[F_WIN1] = metrics.window if metrics.window is not None else (math.nan, math.nan)
    F[F_SEARCH] = math.nan if metrics.path_search is None else metrics.path_search
    return F
