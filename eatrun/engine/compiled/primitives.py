"""numba implementations of the model's polymorphic primitives (:mod:`eatrun.util.xp`).

Importing this module registers them (``numba.extending.overload``), so the kernel functions
of the components, written once against ``eatrun.util.xp.sincos``, ``where``, ... compile
unchanged for the batch engine. ``sincos`` is fdlibm's (:func:`eatrun.engine.compiled.loop._sincos`:
within 2 ulp of libm, no library call). They are small, and LLVM inlines them.
"""

from __future__ import annotations

import math
from eatrun.engine.compiled.jit import HAVE_NUMBA
from eatrun.engine.compiled.sincos import _sincos
from eatrun.util import xp

if HAVE_NUMBA:
    from numba.extending import overload, register_jitable

    @overload(xp.sincos)
    def _sincos_impl(x):  # noqa: ANN202 (numba matches the names, no annotations)
        def impl(x):  # noqa: ANN202
            return _sincos(x)

        return impl

    @overload(xp.sqrt)
    def _sqrt_impl(x):  # noqa: ANN202 (numba matches the names, no annotations)
        def impl(x):  # noqa: ANN202
            return math.sqrt(x)

        return impl

    @overload(xp.atan2)
    def _atan2_impl(y, x):  # noqa: ANN202 (numba matches the names, no annotations)
        def impl(y, x):  # noqa: ANN202
            return math.atan2(y, x)

        return impl

    @overload(xp.fabs)
    def _fabs_impl(x):  # noqa: ANN202 (numba matches the names, no annotations)
        def impl(x):  # noqa: ANN202
            return abs(x)

        return impl

    @overload(xp.where)
    def _where_impl(cond, a, b):  # noqa: ANN202 (numba matches the names, no annotations)
        def impl(cond, a, b):  # noqa: ANN202
            if cond:
                return a
            return b

        return impl

    @overload(xp.clip)
    def _clip_impl(x, lo, hi):  # noqa: ANN202 (numba matches the names, no annotations)
        def impl(x, lo, hi):  # noqa: ANN202
            if x < lo:
                return lo
            if x > hi:
                return hi
            return x

        return impl

    _segment_scalar = register_jitable(xp.segment_scalar)

    @overload(xp.segment)
    def _segment_impl(p, o, n, r):  # noqa: ANN202 (numba matches the names, no annotations)
        def impl(p, o, n, r):  # noqa: ANN202
            return _segment_scalar(p, o, n, r)

        return impl


_REGISTERED: set[int] = set()


def register_helpers() -> None:
    """Give numba every :func:`eatrun.util.xp.kernel_helper` function registered so far (the
    generator calls this before it compiles a module; idempotent)."""
    if not HAVE_NUMBA:
        return
    for fn in xp.KERNEL_HELPERS:
        if id(fn) in _REGISTERED:
            continue
        register_jitable(fn)  # an overload of fn by fn itself (numba's strict=False wrapper)
        _REGISTERED.add(id(fn))
