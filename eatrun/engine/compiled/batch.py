"""Running kernels from Python: a loop's generated module and the shared integrators together.

Every function takes the loop's :class:`~eatrun.engine.compiled.generate.KernelKey` (or its
:class:`~eatrun.engine.compiled.spec.KernelSpec`) and the parameter rows ``F``; the structure
ints ``I`` come from the key.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from eatrun.engine.compiled import perloop
from eatrun.engine.compiled import rows as integrate
from eatrun.engine.compiled.generate import KernelKey, load
from eatrun.engine.compiled.spec import KernelSpec, structure_ints


def _key(k: KernelKey | KernelSpec, scheme: int | None = None) -> KernelKey:
    key = k.key if isinstance(k, KernelSpec) else k
    if scheme is not None and not supports(key, scheme):
        raise ValueError("a loop with a transport delay or a path whose velocity jumps runs on the dp5 scheme only "
                         "(the delay's state history is DP5's dense output; the hold of r at a jump is DP5's)")
    return key


def supports(kernel: KernelKey | KernelSpec, scheme: int) -> bool:
    """The scheme can run this loop (a transport delay needs DP5's dense output, a path whose
    velocity jumps its hold of r)."""
    key = kernel.key if isinstance(kernel, KernelSpec) else kernel
    return scheme == integrate.SCHEME_DP5 or not (key.delay or key.slides)


def run_batch(kernel: KernelKey | KernelSpec, Y0: np.ndarray, F: np.ndarray, t0: float, dt: float, n_steps: int,
              sample_every: int, tol: np.ndarray, M: np.ndarray, Yout: np.ndarray, scheme: int,
              threads: int | None = None) -> None:
    """Integrate every row of Y0 / F / tol into the rows of M and Yout (see
    :func:`eatrun.engine.compiled.integrate.run_rows`), on ``threads`` threads (default: one per
    core), each running a contiguous slice of the rows (the compiled loop releases the GIL).

    DP5 runs on the loop's own integrator (:mod:`eatrun.engine.compiled.perloop`: ``ev`` inlined,
    the same results to the bit) when numba's cache holds it, else on the shared one; a loop that
    has cost more than :data:`perloop.AFTER_S` core-seconds on the shared one in this process gets
    its own compiled in the background for later blocks and sweeps."""
    key = _key(kernel, scheme)
    mod = load(key)
    I = structure_ints(key)
    Y0, F, tol = (np.ascontiguousarray(a, dtype=np.float64) for a in (Y0, F, tol))
    n = Y0.shape[0]
    k = max(1, min(threads or os.cpu_count() or 1, n))
    own = perloop.available(key) if scheme == integrate.SCHEME_DP5 else None
    if own is not None:
        def part(a: int, b: int) -> None:
            own(Y0[a:b], I, F[a:b], t0, dt, n_steps, sample_every, tol[a:b], M[a:b], Yout[a:b])
    else:
        shared = integrate.rows_kernel(scheme)

        def part(a: int, b: int) -> None:
            shared(mod.ev, mod.vw, Y0[a:b], I, F[a:b], t0, dt, n_steps, sample_every, tol[a:b], M[a:b], Yout[a:b])
    start = time.perf_counter()
    if k == 1:
        part(0, n)
    else:
        cuts = np.linspace(0, n, k + 1).astype(int)
        with ThreadPoolExecutor(max_workers=k) as pool:
            jobs = [pool.submit(part, a, b) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]
            for j in jobs:
                j.result()
    if own is None and scheme == integrate.SCHEME_DP5:
        perloop.note_work(key, (time.perf_counter() - start) * k)


def run_one(kernel: KernelKey | KernelSpec, y0: np.ndarray, F: np.ndarray, t0: float, dt: float, n_steps: int,
            sample_every: int, tol: float, M: np.ndarray, Yout: np.ndarray, scheme: int) -> None:
    """One run into the metrics row M and the final state Yout, in this thread."""
    key = _key(kernel, scheme)
    mod = load(key)
    M2, Y2 = M.reshape(1, -1), Yout.reshape(1, -1)
    integrate.rows_kernel(scheme)(mod.ev, mod.vw, np.ascontiguousarray(y0, dtype=np.float64).reshape(1, -1),
                                  structure_ints(key), np.ascontiguousarray(F, dtype=np.float64).reshape(1, -1), t0, dt,
                                  n_steps, sample_every, np.array([tol], dtype=np.float64), M2, Y2)


def run_one_samples(kernel: KernelKey | KernelSpec, y0: np.ndarray, F: np.ndarray, t0: float, dt: float,
                    n_steps: int, sample_every: int, Ys: np.ndarray, scheme: int) -> int:
    """One run keeping every sample's state in Ys (n_y, n_samples); returns the number of
    samples written (fewer if the run failed)."""
    key = _key(kernel, scheme)
    mod = load(key)
    return int(integrate.samples_kernel(scheme)(mod.ev, mod.vw, np.ascontiguousarray(y0, dtype=np.float64),
                                                structure_ints(key), np.ascontiguousarray(F, dtype=np.float64), t0, dt,
                                                n_steps, sample_every, Ys))


def rhs_function(kernel: KernelKey | KernelSpec) -> Any:
    """The loop's compiled LSODA right-hand side ``rhs(t, y, F, G)`` (see the generated module);
    none for a loop with a transport delay (its past is the DP5 integrator's history)."""
    key = _key(kernel)
    if key.delay:
        raise ValueError("a loop with a transport delay has no compiled LSODA right-hand side")
    return load(key).rhs


def rhs(kernel: KernelKey | KernelSpec, t: float, y: np.ndarray, F: np.ndarray, G: np.ndarray) -> np.ndarray:
    """dy/dt of the loop at (t, y) through its compiled right-hand side (with its guard)."""
    return rhs_function(kernel)(t, np.ascontiguousarray(y, dtype=np.float64), F, G)
