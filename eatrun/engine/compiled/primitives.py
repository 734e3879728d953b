"""numba implementations of the model's polymorphic primitives (:mod:`eatrun.util.xp`).

Importing this module registers them (``numba.extending.overload``), so the kernel functions
of the components, written once against ``eatrun.util.xp.sincos``, ``where``, ... compile
unchanged for the batch engine. ``sincos`` is fdlibm's (:func:`eatrun.engine.compiled.loop._sincos`:
within 2 ulp of libm, no library call). Each is inlined at numba's level (they are small).
"""

from __future__ import annotations

import math
from typing import Any

from eatrun.engine.compiled.jit import HAVE_NUMBA
from eatrun.engine.compiled.sincos import _sincos
from eatrun.util import xp

if HAVE_NUMBA:
    from numba.extending import overload

    @overload(xp.sincos, inline="always")
    def _sincos_impl(x: Any) -> Any:
        return lambda x: _sincos(x)

    @overload(xp.sqrt, inline="always")
    def _sqrt_impl(x: Any) -> Any:
        return lambda x: math.sqrt(x)

    @overload(xp.atan2, inline="always")
    def _atan2_impl(y: Any, x: Any) -> Any:
        return lambda y, x: math.atan2(y, x)

    @overload(xp.fabs, inline="always")
    def _fabs_impl(x: Any) -> Any:
        return lambda x: abs(x)

    @overload(xp.where, inline="always")
    def _where_impl(cond: Any, a: Any, b: Any) -> Any:
        return lambda cond, a, b: a if cond else b

    @overload(xp.clip, inline="always")
    def _clip_impl(x: Any, lo: Any, hi: Any) -> Any:
        return lambda x, lo, hi: lo if x < lo else (hi if x > hi else x)

    @overload(xp.segment, inline="always")
    def _segment_impl(p: Any, o: Any, n: Any, r: Any) -> Any:
        def impl(p: Any, o: Any, n: Any, r: Any) -> Any:
            lo, hi = 0, n - 1
            while lo < hi:
                mid = (lo + hi + 1) // 2
                if p[o + mid] <= r:
                    lo = mid
                else:
                    hi = mid - 1
            return lo

        return impl
