"""The compiled integrators' entry points: one run or rows of a block, for every loop.

:func:`rows_kernel` and :func:`samples_kernel` compile (or load from numba's cache) the
integrators of :mod:`eatrun.engine.compiled.integrate` with explicit signatures in which the
loop's ``ev`` and ``vw`` are first-class functions, so one machine code serves every loop.
"""

from __future__ import annotations

import functools
import math
import subprocess
import sys
from typing import Any

import numpy as np

from eatrun.engine.compiled.columns import M_N_SAMPLES, N_M
from eatrun.engine.compiled.generate import EV_TYPE, F_HCAP, N_S, VW_TYPE
from eatrun.engine.compiled.history import HH_CAP, size
from eatrun.engine.compiled.integrate import SCHEME_DP5, _integrate, _integrate_dp5
from eatrun.engine.compiled.jit import njit


def _history(n: int, cap: int) -> np.ndarray:
    H = np.zeros(size(n, cap))
    H[HH_CAP] = cap
    return H


def _one_dp5(ev: object, vw: object, y: np.ndarray, I: np.ndarray, F: np.ndarray, t0: float, dt: float,
             n_steps: int, sample_every: int, tol: float, M: np.ndarray, Ys: np.ndarray, keep: bool) -> None:
    n = y.shape[0]
    yt, dy = np.empty(n), np.empty(n)
    s = np.zeros(N_S)
    K, Q, ynew = np.empty((7, n)), np.empty((n, 4)), np.empty(n)
    H = _history_jit(n, int(F[F_HCAP]))
    _integrate_dp5(ev, vw, y, ynew, yt, dy, K, Q, s, I, F, t0, dt * sample_every, n_steps // sample_every, tol,
                   M, Ys, keep, H)


def _one_rk4(ev: object, vw: object, y: np.ndarray, I: np.ndarray, F: np.ndarray, t0: float, dt: float,
             n_steps: int, sample_every: int, tol: float, M: np.ndarray, Ys: np.ndarray, keep: bool) -> None:
    n = y.shape[0]
    yt, dy, acc = np.empty(n), np.empty(n), np.empty(n)
    s = np.zeros(N_S)
    _integrate(ev, vw, y, yt, dy, acc, s, I, F, t0, dt, n_steps, sample_every, tol, M, Ys, keep, _history_jit(n, 0))


_history_jit = njit(cache=True, error_model="numpy", inline="always")(_history)
_dp5_jit = njit(cache=True, error_model="numpy", inline="always")(_one_dp5)
_rk4_jit = njit(cache=True, error_model="numpy", inline="always")(_one_rk4)


# One function per scheme (near-copies on purpose): a run-time scheme argument would compile both
# integrators into every entry point, and numba caches only module-level functions, so a
# factory of closures could not be cached.


def _rows_dp5(ev: object, vw: object, Y0: np.ndarray, I: np.ndarray, F: np.ndarray, t0: float, dt: float,
              n_steps: int, sample_every: int, tol: np.ndarray, M: np.ndarray, Yout: np.ndarray) -> None:
    n = Y0.shape[1]
    y = np.empty(n)
    Ys = np.empty((n, 1))
    for k in range(Y0.shape[0]):
        for i in range(n):
            y[i] = Y0[k, i]
        _dp5_jit(ev, vw, y, I, F[k], t0, dt, n_steps, sample_every, tol[k], M[k], Ys, False)
        for i in range(n):
            Yout[k, i] = y[i]


def _rows_rk4(ev: object, vw: object, Y0: np.ndarray, I: np.ndarray, F: np.ndarray, t0: float, dt: float,
              n_steps: int, sample_every: int, tol: np.ndarray, M: np.ndarray, Yout: np.ndarray) -> None:
    n = Y0.shape[1]
    y = np.empty(n)
    Ys = np.empty((n, 1))
    for k in range(Y0.shape[0]):
        for i in range(n):
            y[i] = Y0[k, i]
        _rk4_jit(ev, vw, y, I, F[k], t0, dt, n_steps, sample_every, tol[k], M[k], Ys, False)
        for i in range(n):
            Yout[k, i] = y[i]


def _samples_dp5(ev: object, vw: object, y0: np.ndarray, I: np.ndarray, F: np.ndarray, t0: float, dt: float,
                 n_steps: int, sample_every: int, Ys: np.ndarray) -> int:
    M = np.empty(N_M)
    y = y0.copy()
    _dp5_jit(ev, vw, y, I, F, t0, dt, n_steps, sample_every, math.inf, M, Ys, True)
    return int(M[M_N_SAMPLES])


def _samples_rk4(ev: object, vw: object, y0: np.ndarray, I: np.ndarray, F: np.ndarray, t0: float, dt: float,
                 n_steps: int, sample_every: int, Ys: np.ndarray) -> int:
    M = np.empty(N_M)
    y = y0.copy()
    _rk4_jit(ev, vw, y, I, F, t0, dt, n_steps, sample_every, math.inf, M, Ys, True)
    return int(M[M_N_SAMPLES])


_DEPENDENCIES = ("rows", "integrate", "views", "columns", "generate", "sincos", "jit", "history", "slide")
"""The modules whose code the compiled integrators contain (this one and what it inlines)."""


def _cache_folder() -> Any:
    """The folder where numba keeps this package's machine code: ``__pycache__`` beside the
    sources, or its mirror under ``NUMBA_CACHE_DIR`` (or numba's fallback for a read-only
    install); every module of this folder shares it."""
    from pathlib import Path

    try:
        return Path(njit(cache=True)(_history)._cache._cache_path)
    except Exception:  # noqa: BLE001 - numba's cache internals: the default place
        return Path(__file__).parent / "__pycache__"


@functools.cache
def _fresh_cache() -> None:
    """Drop numba's cached integrators when any module they are compiled from changed.

    numba checks only the modification time of this file; a change in views.py or columns.py
    alone would otherwise load machine code built from the old text. The stamp and the files
    are in numba's own cache folder (:func:`_cache_folder`), so ``NUMBA_CACHE_DIR`` is covered."""
    import hashlib
    import importlib
    import inspect

    digest = hashlib.sha256(b"".join(inspect.getsource(importlib.import_module(f"eatrun.engine.compiled.{m}")).encode()
                                     for m in _DEPENDENCIES)).hexdigest()
    folder = _cache_folder()
    stamp = folder / "rows.sources.sha256"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for m in _DEPENDENCIES:
            for f in folder.glob(f"{m}.*.nb[ic]"):
                f.unlink()
        stamp.write_text(digest)
    except OSError:  # a read-only install: numba then falls back to its own cache location
        pass


_PREFETCH: dict[int, subprocess.Popen[bytes]] = {}
"""Background processes compiling a scheme's integrators into numba's cache (:func:`prefetch`)."""


def _rows_signature() -> Any:
    from numba import types as nt

    f1, f2, i1 = nt.float64[::1], nt.float64[:, ::1], nt.int64[::1]
    return nt.void(EV_TYPE, VW_TYPE, f2, i1, f2, nt.float64, nt.float64, nt.int64, nt.int64, f1, f2, f2)


def _cached(scheme: int) -> bool:
    """numba's cache holds the rows integrator of ``scheme`` (its index file exists; the
    stamp of :func:`_fresh_cache` has dropped it if its sources changed). True where this
    cannot be told (nothing is then started in the background)."""
    try:
        d = njit(cache=True, nogil=True, error_model="numpy")(_rows_dp5 if scheme == SCHEME_DP5 else _rows_rk4)
        from pathlib import Path

        return Path(d._cache._cache_file._index_path).exists()
    except Exception:  # noqa: BLE001 - numba's cache internals: then assume it is there
        return True


def prefetch(scheme: int) -> bool:
    """Start compiling the rows integrator of ``scheme`` into numba's cache in a background
    process, if the cache lacks it (the first sweep on a machine): it then compiles on the
    other core while this process compiles the loop's own module (about 10 s and 2-4 s
    here), and :func:`rows_kernel` waits for it and loads the result. True if that compile
    was started (now or by an earlier call): this process will wait for it."""
    if scheme in _PREFETCH:
        return True
    _fresh_cache()
    if _cached(scheme):
        return False
    code = f"from eatrun.engine.compiled.rows import rows_kernel; rows_kernel({int(scheme)})"
    try:
        _PREFETCH[scheme] = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL,
                                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:  # no process: rows_kernel compiles here
        return False
    return True


@functools.cache
def rows_kernel(scheme: int) -> Any:
    """``run_rows(ev, vw, Y0, I, F, t0, dt, n_steps, sample_every, tol, M, Yout)`` of ``scheme``:
    integrate every row of Y0 / F / tol and fold the samples into the rows of the metrics M
    (columns M_*, definitions as eatrun.analysis.metrics); final states into Yout.

    The samples are at t0 + k dt sample_every, k = 0 .. n_steps / sample_every (the output
    grid of :func:`eatrun.engine.simulate.simulate`). :data:`SCHEME_RK4` steps by dt;
    :data:`SCHEME_DP5` chooses its own steps (tolerances F[F_RTOL], F[F_ATOL], largest step
    F[F_HMAX]) and evaluates the samples on its dense output. A state that is non-finite,
    beyond F[F_BOUND], or where the controller is singular ends a run: status 1 and the time
    of that sample (RK4: of that step); metrics cover the samples before it. Releases the GIL.

    Compiled (or loaded from numba's cache) on the first call in a process, one scheme at a
    time (a sweep compiles only DP5), for every loop at once: ``ev`` and ``vw`` are first-class
    functions of fixed signatures. A :func:`prefetch` of the scheme still compiling is waited for."""
    job = _PREFETCH.pop(scheme, None)
    if job is not None:
        job.wait()
    _fresh_cache()
    return njit(_rows_signature(), cache=True, nogil=True, error_model="numpy")(
        _rows_dp5 if scheme == SCHEME_DP5 else _rows_rk4)


@functools.cache
def samples_kernel(scheme: int) -> Any:
    """``run_samples(ev, vw, y0, I, F, t0, dt, n_steps, sample_every, Ys)`` of ``scheme``: one run
    keeping every sample's state in Ys (n_y, n_samples); returns the number of samples written
    (fewer if the run failed). Compiled on first use, as :func:`rows_kernel`."""
    from numba import types as nt

    _fresh_cache()
    f1, f2, i1 = nt.float64[::1], nt.float64[:, ::1], nt.int64[::1]
    sig = nt.int64(EV_TYPE, VW_TYPE, f1, i1, f1, nt.float64, nt.float64, nt.int64, nt.int64, f2)
    return njit(sig, cache=True, nogil=True, error_model="numpy")(_samples_dp5 if scheme == SCHEME_DP5 else _samples_rk4)
