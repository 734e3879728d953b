"""Compiled (numba) kernels of the closed loop: the engine behind sweeps and ``simulation.rhs: compiled``.

There is one definition of every equation: the components' kernel functions in
:mod:`eatrun.model` (plants, controllers, paths, rate laws, perturbation profiles). This
package compiles them; it holds no model of its own.

- :mod:`~eatrun.engine.compiled.generate`: per loop structure, a generated module composing the
  components' kernel functions into the loop's evaluation ``ev``, its path views ``vw`` and its
  LSODA right-hand side, compiled and cached on disk;
- :mod:`~eatrun.engine.compiled.spec`: a loop as its structure key, structure ints ``I`` and
  parameter row ``F`` (:func:`kernel_spec`);
- :mod:`~eatrun.engine.compiled.integrate`: the integrators (DP5 with error control, RK4) and
  the metrics folded in at the output samples, compiled once for every loop (``ev`` and ``vw``
  are first-class function arguments);
- :mod:`~eatrun.engine.compiled.perloop`: a loop's own DP5 rows integrator (the same functions,
  its ``ev`` inlined; the same results to the bit), compiled in the background for loops swept
  at length and used by :func:`run_batch` once cached;
- :mod:`~eatrun.engine.compiled.batch`: :func:`run_batch` (threads over runs), :func:`run_one`,
  :func:`run_one_samples`, :func:`rhs`;
- :mod:`~eatrun.engine.compiled.views`: the path error, schedule error, mission end, settling
  and window metrics of those samples (:func:`view_metrics` names them);
- :mod:`~eatrun.engine.compiled.primitives`: numba forms of :mod:`eatrun.util.xp`;
- :mod:`~eatrun.engine.compiled.columns`: the columns of the metrics array;
- :mod:`~eatrun.engine.compiled.history`: the state history a transport delay reads (DP5);
- :mod:`~eatrun.engine.compiled.slide`: the hold of r at a velocity jump of the path (DP5);
- :mod:`~eatrun.engine.compiled.jit`: numba or its stand-ins, and the ``WARM`` flag.

Covered: every plant, controller, path and rate law with kernel functions (all built-in
ones; the Section 1 forms included) and the perturbations delta, saturation (with
anti-windup), parameter_mismatch, actuator_lag, delay (DP5 only), sensor_noise and wind, and
paths whose velocity jumps (the corner path; DP5 only, with the hold of r where the rate law
traps it). Not covered (the callers fall back to the scipy engine): the PF projection, plugin
perturbations, plugin controllers without a ``kernel``.
"""

from __future__ import annotations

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
    M_MAX_RMT,
    M_MAX_TD,
    M_MIN_TD,
    M_MIN_Y,
    M_NFEV,
    M_N_REJECTED,
    M_N_HOLDS,
    M_N_SAMPLES,
    M_N_STEPS,
    M_PATH_FINAL,
    M_PATH_IAE,
    M_PATH_ISE,
    M_PATH_MAX,
    M_PEAK_U,
    M_R0,
    M_REASON,
    M_SCHED_FINAL,
    M_SCHED_IAE,
    M_SCHED_ISE,
    M_SCHED_MAX,
    M_SETTLED,
    M_SIG_MAX,
    M_SIG_MIN,
    M_STATUS,
    M_T1PCT,
    M_T_COMPLETE,
    M_T_END,
    M_T_EVENT,
    M_T_START,
    M_V0,
    M_VF,
    M_WIN_ISE_E,
    M_WIN_ISE_P,
    M_WIN_ISE_S,
    M_WIN_MAX_E,
    M_WIN_MAX_P,
    M_WIN_MAX_S,
    M_WIN_N,
    M_WIN_T0,
    M_WIN_TL,
    N_M,
    REASON_BOUND,
    REASON_HISTORY,
    REASON_MAX_STEPS,
    REASON_NONFINITE,
    REASON_SINGULAR,
    REASON_STEP_SMALL,
)
from eatrun.engine.compiled.integrate import (
    DP5_FASTMATH,
    DP_A,
    DP_B,
    DP_C,
    DP_E,
    DP_MAX_FACTOR,
    DP_MIN_FACTOR,
    DP_P,
    DP_SAFETY,
    SCHEME_DP5,
    SCHEME_RK4,
    SCHEMES,
)
from eatrun.engine.compiled.rows import (
    rows_kernel,
    samples_kernel,
)
from eatrun.engine.compiled.batch import (
    rhs,
    rhs_function,
    run_batch,
    run_one,
    run_one_samples,
    supports,
)
from eatrun.engine.compiled.generate import (
    F_ATOL,
    F_BOUND,
    F_END_X,
    F_END_Y,
    F_HCAP,
    F_HMAX,
    F_HOLD,
    F_MAXSTEPS,
    F_PATH_END,
    F_PATH_OFFSET,
    F_PATH_W,
    F_RTOL,
    F_SEARCH,
    F_WIN0,
    F_WIN1,
    H_NAMES,
    MAX_ACT,
    MAX_IN,
    N_HEAD,
    N_I,
    KernelKey,
    cache_root,
    kernel_source,
)
from eatrun.engine.compiled import jit
from eatrun.engine.compiled.jit import (
    HAVE_NUMBA,
)
from eatrun.engine.compiled.sincos import (
    SINCOS_MAX_ARG,
)
from eatrun.engine.compiled.spec import (
    KernelSpec,
    kernel_spec,
    structure_ints,
    with_metrics,
)
from eatrun.engine.compiled.views import (
    view_metrics,
)

__all__ = [
    "jit",
    "DP5_FASTMATH",
    "DP_A",
    "DP_B",
    "DP_C",
    "DP_E",
    "DP_MAX_FACTOR",
    "DP_MIN_FACTOR",
    "DP_P",
    "DP_SAFETY",
    "F_ATOL",
    "F_BOUND",
    "F_END_X",
    "F_END_Y",
    "F_HCAP",
    "F_HMAX",
    "F_HOLD",
    "F_MAXSTEPS",
    "F_PATH_END",
    "F_PATH_OFFSET",
    "F_PATH_W",
    "F_RTOL",
    "F_SEARCH",
    "F_WIN0",
    "F_WIN1",
    "HAVE_NUMBA",
    "H_NAMES",
    "KernelKey",
    "KernelSpec",
    "MAX_ACT",
    "MAX_IN",
    "M_CLIP",
    "M_CLIP_ANY",
    "M_CONV",
    "M_FINAL_ERR",
    "M_FINAL_R",
    "M_FINAL_RMT",
    "M_IAE",
    "M_ISE",
    "M_LAST_ABOVE",
    "M_MAX_ERR",
    "M_MAX_RMT",
    "M_MAX_TD",
    "M_MIN_TD",
    "M_MIN_Y",
    "M_NFEV",
    "M_N_REJECTED",
    "M_N_HOLDS",
    "M_N_SAMPLES",
    "M_N_STEPS",
    "M_PATH_FINAL",
    "M_PATH_IAE",
    "M_PATH_ISE",
    "M_PATH_MAX",
    "M_PEAK_U",
    "M_R0",
    "M_REASON",
    "M_SCHED_FINAL",
    "M_SCHED_IAE",
    "M_SCHED_ISE",
    "M_SCHED_MAX",
    "M_SETTLED",
    "M_SIG_MAX",
    "M_SIG_MIN",
    "M_STATUS",
    "M_T1PCT",
    "M_T_COMPLETE",
    "M_T_END",
    "M_T_EVENT",
    "M_T_START",
    "M_V0",
    "M_VF",
    "M_WIN_ISE_E",
    "M_WIN_ISE_P",
    "M_WIN_ISE_S",
    "M_WIN_MAX_E",
    "M_WIN_MAX_P",
    "M_WIN_MAX_S",
    "M_WIN_N",
    "M_WIN_T0",
    "M_WIN_TL",
    "N_HEAD",
    "N_I",
    "N_M",
    "REASON_BOUND",
    "REASON_HISTORY",
    "REASON_MAX_STEPS",
    "REASON_NONFINITE",
    "REASON_SINGULAR",
    "REASON_STEP_SMALL",
    "SCHEMES",
    "SCHEME_DP5",
    "SCHEME_RK4",
    "SINCOS_MAX_ARG",
    "cache_root",
    "kernel_source",
    "kernel_spec",
    "rhs",
    "rhs_function",
    "run_batch",
    "run_one",
    "run_one_samples",
    "supports",
    "rows_kernel",
    "samples_kernel",
    "structure_ints",
    "view_metrics",
    "with_metrics",
]
