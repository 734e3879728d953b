"""Loading (or, the first time on a machine, compiling) the compiled engine in this process.

After :func:`warm_up`, ``simulation.rhs: auto`` uses the compiled right-hand side (the flag
lives in :mod:`eatrun.engine.compiled.jit`). It builds small scenarios, so it sits above the
scenario loader.
"""

from __future__ import annotations

import math

import numpy as np

from eatrun.engine.compiled import jit
from eatrun.engine.compiled.batch import rhs, run_batch, run_one_samples
from eatrun.engine.compiled.integrate import N_M, SCHEMES
from eatrun.engine.compiled.spec import kernel_spec
from eatrun.scenario.build import build_loop, initial_state
from eatrun.scenario.load import load_scenario_text

DEFAULT_TEXTS = ("name: w\nplant: {type: pvtol}\n", "name: w\nplant: {type: integrator}\n")
"""The loops :func:`warm_up` loads by default: the Table 1 PVTOL and the one-state system."""


def warm_up(texts: tuple[str, ...] = DEFAULT_TEXTS) -> bool:
    """Load (or compile, the first time on a machine) the integrators and the kernels of the
    scenarios ``texts`` in this process. Returns True when the compiled engine is available.
    Takes about 1 s with a warm on-disk cache."""
    if not jit.HAVE_NUMBA:
        return False
    for text in texts:
        s = load_scenario_text(text, "<warm-up>", []).scenario
        loop = build_loop(s)
        spec = kernel_spec(loop, 1e6)
        if spec is None:
            continue
        y0 = initial_state(s, loop)
        rhs(spec, 0.0, y0, spec.F, np.array([math.inf]))
        M, Yout = np.zeros((1, N_M)), np.zeros((1, spec.n_y))
        for scheme in SCHEMES.values():
            run_batch(spec, y0[None, :], spec.F[None, :], 0.0, 1e-3, 2, 1, np.array([0.05]), M, Yout, scheme)
            run_one_samples(spec, y0, spec.F, 0.0, 1e-3, 2, 1, np.zeros((spec.n_y, 3)), scheme)
    jit.WARM = True
    return True
