"""numba's ``njit`` and ``prange``, or plain-Python stand-ins where numba is missing.

numba is a declared dependency; without it the Python engine still works (``HAVE_NUMBA`` is
then False and callers fall back to the scipy engine).
"""

from __future__ import annotations

from typing import Any

try:  # numba is a declared dependency; without it the Python engine still works.
    from numba import njit, prange

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is missing
    HAVE_NUMBA = False

    def njit(*args: Any, **kwargs: Any) -> Any:  # type: ignore[no-redef]
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

    prange = range  # type: ignore[assignment]


WARM = False
"""True once :func:`eatrun.scenario.warmup.warm_up` has loaded the kernels in this process (``simulation.rhs: auto``)."""

