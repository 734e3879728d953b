"""ODEPACK's LSODA for the scipy engine, without the cost of importing ``scipy.integrate``.

``import scipy.integrate`` takes about 0.5 s under scipy 1.17 on this project's machine (its
``__init__`` loads ``scipy.special``, ``scipy.optimize`` and ``scipy.sparse.linalg`` for quadrature
and boundary-value solvers), eight times the Table 1 LSODA run it serves and most of an
``eatrun simulate`` process. :func:`odeint` calls the same compiled function that
:func:`scipy.integrate.odeint` calls (``scipy.integrate._odepack.odeint``), loaded from scipy's
installation on its own and registered under its own name, so a later ``import scipy.integrate``
uses that very module. Results are bit for bit those of :func:`scipy.integrate.odeint`
(``tests/engine/test_odepack.py``).

The extension's call is private to scipy. It is checked once per process on a problem with a
closed-form solution; if the extension is missing, its call has changed or the check fails, this
module imports ``scipy.integrate`` and uses its public ``odeint`` instead (slower to start, same
numbers).
"""

from __future__ import annotations

import functools
import importlib.machinery
import importlib.util
import math
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

MESSAGES = {2: "Integration successful.",
            1: "Nothing was done; the integration time was 0.",
            -1: "Excess work done on this call (perhaps wrong Dfun type).",
            -2: "Excess accuracy requested (tolerances too small).",
            -3: "Illegal input detected (internal error).",
            -4: "Repeated error test failures (internal error).",
            -5: "Repeated convergence failures (perhaps bad Jacobian or tolerances).",
            -6: "Error weight became zero during problem.",
            -7: "Internal workspace insufficient to finish (internal error).",
            -8: "Run terminated (internal error)."}
"""LSODA's ``istate`` on return and scipy's message for it (``scipy.integrate._odepack_py``)."""

_NAME = "scipy.integrate._odepack"


def _load_extension() -> Any | None:
    """scipy's compiled ``_odepack`` module, loaded without its package's ``__init__``; None
    if it is not found."""
    if _NAME in sys.modules:
        return sys.modules[_NAME]
    import scipy

    folder = Path(scipy.__file__).parent / "integrate"
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = folder / f"_odepack{suffix}"
        if path.is_file():
            spec = importlib.util.spec_from_file_location(_NAME, path)
            if spec is None or spec.loader is None:
                return None
            module = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(module)
            sys.modules[_NAME] = module
            return module
    return None


def _direct(ext: Any, func: Callable[..., Any], y0: np.ndarray, t: np.ndarray, args: tuple[Any, ...],
            rtol: float, atol: float, hmax: float, mxstep: int) -> tuple[np.ndarray, dict[str, Any]]:
    # The argument list of scipy.integrate.odeint's own call (scipy >= 1.1, when tfirst came).
    sol, info, istate = ext.odeint(func, np.array(y0, dtype=float), np.array(t, dtype=float), args, None, 0, -1, -1,
                                   1, rtol, atol, None, 0.0, hmax, 0.0, 0, mxstep, 0, 12, 5, 1)
    info["message"] = MESSAGES.get(int(istate), f"LSODA returned istate {int(istate)}")
    return sol, info


@functools.cache
def _solver() -> Callable[..., tuple[np.ndarray, dict[str, Any]]]:
    """The direct call if scipy's extension loads and solves y' = -y on [0, 1] to e^-1;
    otherwise scipy.integrate.odeint through its public wrapper."""
    try:
        ext = _load_extension()
        if ext is not None:
            sol, info = _direct(ext, lambda t, y: -y, np.array([1.0]), np.array([0.0, 1.0]), (), 1e-10, 1e-12,
                                0.0, 500)
            if (sol.shape == (2, 1) and abs(sol[1, 0] - math.exp(-1.0)) < 1e-8
                    and info["message"] == MESSAGES[2] and {"nst", "nfe", "tcur"} <= set(info)):
                return functools.partial(_direct, ext)
    except Exception:  # noqa: BLE001 - any change in scipy's private call: use the public one
        return _public
    return _public


def _public(func: Callable[..., Any], y0: np.ndarray, t: np.ndarray, args: tuple[Any, ...], rtol: float,
            atol: float, hmax: float, mxstep: int) -> tuple[np.ndarray, dict[str, Any]]:
    import scipy.integrate  # the public path: only when the direct call failed its check

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol, info = scipy.integrate.odeint(func, y0, t, args=args, tfirst=True, rtol=rtol, atol=atol,
                                           full_output=True, hmax=hmax, mxstep=mxstep)
    return sol, info


def odeint(func: Callable[..., Any], y0: np.ndarray, t: np.ndarray, args: tuple[Any, ...] = (), *,
           rtol: float, atol: float, hmax: float = 0.0, mxstep: int = 0) -> tuple[np.ndarray, dict[str, Any]]:
    """LSODA on ``func(t, y, *args)`` from ``y0`` at the increasing times ``t``, as
    ``scipy.integrate.odeint(func, y0, t, args, tfirst=True, rtol=rtol, atol=atol,
    full_output=True, hmax=hmax, mxstep=mxstep)``, without its warnings.

    Parameters
    ----------
    func : callable
        Right-hand side ``func(t, y, *args)`` (t in s), returning dy/dt.
    y0 : ndarray
        Initial state.
    t : ndarray
        Output times, s, increasing; ``t[0]`` is the initial time.
    args : tuple
        Extra arguments to ``func``.
    rtol, atol : float
        LSODA's relative and absolute tolerances.
    hmax : float
        Largest step, s (0: no limit).
    mxstep : int
        Most internal steps per output interval (0: LSODA's default, 500).

    Returns
    -------
    sol : ndarray, shape (len(t), len(y0))
        The state at each time in ``t`` (rows after a failure are not meaningful).
    info : dict
        scipy's ``infodict`` (``nst``, ``nfe``, ``tcur``, ...) with ``message``.
    """
    return _solver()(func, y0, t, args, rtol, atol, hmax, mxstep)
