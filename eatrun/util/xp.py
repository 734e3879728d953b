"""Array namespaces so one piece of model code serves scalars and arrays.

Model equations (paths, plants, controllers, rate laws) are written once, element by
element, against a namespace ``xp`` that provides ``sin``, ``cos``, ``sqrt``, ``atan2``,
``abs``, ``tan`` and ``where``. With :data:`SCALAR` every element is a Python float and the
right-hand side costs a few microseconds (the adaptive solver calls it thousands of times);
with :data:`ARRAY` every element is a numpy array over output samples or over the runs of a
sweep, so post-processing and batch integration use exactly the same equations.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np


def _where_scalar(cond: bool, a: float, b: float) -> float:
    return a if cond else b


SCALAR = SimpleNamespace(
    sin=math.sin,
    cos=math.cos,
    tan=math.tan,
    sqrt=math.sqrt,
    atan2=math.atan2,
    abs=abs,
    where=_where_scalar,
    minimum=min,
    maximum=max,
    is_array=False,
)

ARRAY = SimpleNamespace(
    sin=np.sin,
    cos=np.cos,
    tan=np.tan,
    sqrt=np.sqrt,
    atan2=np.arctan2,
    abs=np.abs,
    where=np.where,
    minimum=np.minimum,
    maximum=np.maximum,
    is_array=True,
)


# --------------------------------------------------------------------------- polymorphic primitives
#
# The model's kernel functions (``*_flat``, ``*_rhs``, ``*_control``, ``*_sigma`` in the component
# files) are written once against these functions instead of a namespace argument. Each works on
# Python floats (the scipy engine's right-hand side: math, no numpy overhead) and on numpy arrays
# (post-processing over samples); :mod:`eatrun.engine.compiled.primitives` registers numba
# implementations of the same names, so the very same kernel functions compile for the batch
# engine. Branches on state values are written with :func:`where` (both sides are evaluated);
# branches on parameters (floats in every mode) may be plain ``if``.


KERNEL_HELPERS: list[Any] = []
"""Plain functions that kernel functions call (see :func:`kernel_helper`)."""


def kernel_helper(fn: Any) -> Any:
    """Mark ``fn`` as called by kernel functions: it is then compiled with them (numba needs
    to know every function a compiled function calls). Returns ``fn`` unchanged."""
    KERNEL_HELPERS.append(fn)
    return fn


def sincos(x: Any) -> tuple[Any, Any]:
    """(sin x, cos x)."""
    if type(x) is float:
        return math.sin(x), math.cos(x)
    return np.sin(x), np.cos(x)


def sqrt(x: Any) -> Any:
    return math.sqrt(x) if type(x) is float else np.sqrt(x)


def atan2(y: Any, x: Any) -> Any:
    return math.atan2(y, x) if type(y) is float and type(x) is float else np.arctan2(y, x)


def fabs(x: Any) -> Any:
    return abs(x)


def where(cond: Any, a: Any, b: Any) -> Any:
    """``a`` where ``cond`` else ``b`` (both already evaluated)."""
    if type(cond) is bool:
        return a if cond else b
    return np.where(cond, a, b)


def clip(x: Any, lo: float, hi: float) -> Any:
    """x limited to [lo, hi] (NaN stays NaN)."""
    if type(x) is float:
        return lo if x < lo else (hi if x > hi else x)
    return np.minimum(np.maximum(x, lo), hi)


def segment_scalar(p: Any, o: int, n: int, r: float) -> int:
    """:func:`segment` for a float r, by bisection (also the compiled engine's form of it)."""
    lo, hi = 0, n - 1
    while lo < hi:  # the last k with p[o + k] <= r
        mid = (lo + hi + 1) // 2
        if p[o + mid] <= r:
            lo = mid
        else:
            hi = mid - 1
    return lo


def segment(p: Any, o: int, n: int, r: Any) -> Any:
    """Index k in [0, n - 1] of the interval [p[o + k], p[o + k + 1]) holding r, for n + 1
    increasing knots p[o], ..., p[o + n] (r before the first knot: 0; at or after the last: n - 1)."""
    if type(r) is float:
        return segment_scalar(p, o, n, r)
    knots = np.asarray(p[o:o + n + 1], dtype=float)
    return np.clip(np.searchsorted(knots, r, side="right") - 1, 0, n - 1)
