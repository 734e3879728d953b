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
