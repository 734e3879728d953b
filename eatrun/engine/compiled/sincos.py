"""sin and cos of one angle in one inlined call, without a library call (the batch engine's)."""

from __future__ import annotations

import math

from eatrun.engine.compiled.jit import njit

# sin and cos in one inlined call, for the DP5 loop: fdlibm's argument reduction (x - n pi/2,
# pi/2 in three parts; exact products for |n| < 2^20) and its kernels __kernel_sin/__kernel_cos
# on [-pi/4, pi/4] (Sun Microsystems, 1993; the coefficients are fdlibm's).
_INV_PIO2 = 6.36619772367581382433e-01
_PIO4 = 0.7853981633974483
_PIO2_1, _PIO2_2, _PIO2_2T = 1.57079632673412561417e+00, 6.07710050630396597660e-11, 2.02226624879595063154e-21
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
SINCOS_MAX_ARG = 1.0e6
"""Beyond this |x| (and for non-finite x), :func:`_sincos` calls libm's sin and cos."""


@njit(cache=True, error_model="numpy", inline="always")
def _sincos(x: float) -> tuple[float, float]:
    """(sin x, cos x), each within 2 ulp of libm's (tested), without a library call.

    Why: in the DP5 loop two libm calls per angle (theta, and the path's angle) cost 14 % of a
    run more than this, mostly through the registers every call must save. Arguments within
    pi/4 (theta, most of the time) skip the reduction; beyond :data:`SINCOS_MAX_ARG` and for
    non-finite x it calls libm."""
    ax = abs(x)
    fn = 0.0  # then y = x exactly
    if ax > _PIO4 and ax < SINCOS_MAX_ARG:
        fn = math.floor(x * _INV_PIO2 + 0.5)
    y = ((x - fn * _PIO2_1) - fn * _PIO2_2) - fn * _PIO2_2T
    z = y * y
    sn = y + z * y * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    r = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    cs = w + (((1.0 - w) - hz) + z * r)
    q = int(fn) & 3
    if q & 1:
        sn, cs = cs, -sn
    if q & 2:
        sn, cs = -sn, -cs
    if not ax < SINCOS_MAX_ARG:  # also NaN
        sn, cs = math.sin(x), math.cos(x)
    return sn, cs
