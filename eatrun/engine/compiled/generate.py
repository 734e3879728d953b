"""Generated kernels: a closed loop's evaluation composed from its components' kernel functions.

Every plant, controller, path, rate law and perturbation is written once, as kernel functions
of a parameter vector in its own file (:mod:`eatrun.model`). For a loop *structure* (which
kernel functions, which actuator signals are scaled, limited, lagged; which states are noisy;
which take a wind force: a :class:`KernelKey`), :func:`kernel_source` writes a small Python
module that imports those functions, compiles each with numba, and composes them into

- ``ev(t, y, F, dy, s, H)``: the loop at (t, y), in the order of
  :meth:`eatrun.model.system.ClosedLoop._core` (measured state -> path -> controller ->
  actuator signals -> delta -> delay -> lag -> anti-windup and saturation -> plant + wind, and
  the rate law): dy/dt into ``dy``, the signals the metrics need into ``s`` (slots ``S_*``);
  returns 1 where the controller is singular. A delayed signal is the same chain evaluated at
  t - tau on the state the integrator's history ``H`` gives (:mod:`eatrun.engine.compiled.history`);
- ``vw(F, px, py, pz, r, W, rs)``: the path error at r (the path's ``distance_kernel``, or a grid
  search with Newton refinement as :func:`eatrun.analysis.metrics.closest_point`) and the
  schedule reference p_des(rs) (x, y, z; z = 0 for a planar plant);
- ``rhs(t, y, F, G)``: dy/dt for LSODA, with the divergence guard.

The integrators (:mod:`eatrun.engine.compiled.integrate`) are compiled once, for every loop:
they take ``ev`` and ``vw`` as first-class functions of fixed signatures (:data:`EV_SIG`,
:data:`VW_SIG`). So a new loop costs only its own small module's compile (seconds), and a new
plant, path, rate law or controller needs no engine edit. Parameters live in the run's row
``F``: a fixed header (:data:`H_NAMES`), then each component's ``params`` at offsets the
generator computes from the key (the path's, variable in length, last, its offset in the
header). Generated files live in the kernel cache (:func:`cache_root`) under a name that
hashes their text and the source of every module they import; numba caches the machine code
beside them.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import os
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from eatrun import __version__
from eatrun.engine.compiled.jit import HAVE_NUMBA
from eatrun.model.paths.extent import COARSE_POINTS, COARSE_STEP, NEWTON_STEPS, REFINED

# --------------------------------------------------------------------------- the F row's header
H_NAMES = ("bound", "rtol", "atol", "hmax", "max_steps", "hold", "win0", "win1", "search", "path_w",
           "path_end", "end_x", "end_y", "path_offset", "r0_table", "table_h", "table_n", "table_offset", "end_z",
           "history_cap", "knot_t0", "knot_dt0", "knot_t1", "knot_dt1")
"""Slots 0.. of every run's parameter row: the divergence bound on |y|; DP5 tolerances, largest
step (s, inf: none) and step budget; metrics.hold_time (s), metrics.window (s, NaN: none),
metrics.path_search (units of r, NaN: path_w, the path's default half-width); the path's end
(units of r, inf: none) and end point (m); where the path's parameters start; the grid-search
table of path positions (first node, spacing, nodes, offset; 0 nodes: none); the end point's z (a
3D plant's); the capacity (steps) of the state history a transport delay reads (0: no delay;
:mod:`eatrun.engine.compiled.history`); the first sample time and spacing (s; spacing 0: none) of
up to two grids of sampled profiles (sensor noise, random wind), whose knots the DP5 steps end on."""
(F_BOUND, F_RTOL, F_ATOL, F_HMAX, F_MAXSTEPS, F_HOLD, F_WIN0, F_WIN1, F_SEARCH, F_PATH_W, F_PATH_END,
 F_END_X, F_END_Y, F_PATH_OFFSET, F_TABLE_R0, F_TABLE_H, F_TABLE_N, F_TABLE_OFFSET, F_END_Z,
 F_HCAP, F_KNOT_T0, F_KNOT_DT0, F_KNOT_T1, F_KNOT_DT1) = range(len(H_NAMES))
N_KNOT_GRIDS = 2
N_HEAD = len(H_NAMES)

# --------------------------------------------------------------------------- I: the structure ints
I_NY, I_R, I_NACT, I_NIN, I_PX, I_PY, I_ALT, I_TD, I_PZ, I_DELAY, I_SLIDE = range(11)
"""Ints the integrators read: n_y, the index of r in y, actuator signals, inputs, the position
states (y: -1 for a one-coordinate plant), the altitude state for ``min_y`` and the thrust
command for ``max_T_d``/``min_T_d`` (-1: none), the third position state (z: -1 for a planar plant),
1 if the loop has a transport delay (its ``ev`` reads the integrator's state history), 1 if the
path's velocity jumps (the DP5 integrator then holds r where the rate law traps it: ``slides``)."""
N_I = 11

# --------------------------------------------------------------------------- s: the signals slots
S_V, S_G, S_SIGMA, S_RX, S_RY, S_RZ = range(6)
MAX_IN = MAX_ACT = 8
MAX_RATE_PARAMS = 4
"""Parameters a rate law may have (after its code in F)."""
S_U = 8
S_APRE = S_U + MAX_IN
S_A = S_APRE + MAX_ACT
N_S = S_A + MAX_ACT
"""``ev`` writes V, g, sigma, the reference position at r (x, y, z), the inputs u, the actuator signals
before clipping (a_pre) and applied (a) into these slots."""

if HAVE_NUMBA:
    from numba import types as _t

    _A = _t.float64[::1]
    EV_SIG = _t.int64(_t.float64, _A, _A, _A, _A, _A)
    VW_SIG = _t.UniTuple(_t.float64, 4)(_A, _t.float64, _t.float64, _t.float64, _t.float64, _t.float64, _t.float64)
    RHS_SIG = _A(_t.float64, _A, _A, _A)
    EV_TYPE = _t.FunctionType(EV_SIG)
    VW_TYPE = _t.FunctionType(VW_SIG)
else:  # pragma: no cover - exercised only where numba is missing
    EV_SIG = VW_SIG = RHS_SIG = EV_TYPE = VW_TYPE = None


def _ref(fn: Any) -> str:
    return f"{fn.__module__}:{fn.__qualname__}"


@dataclass(frozen=True)
class KernelKey:
    """A loop's structure: everything its generated module is a function of (picklable).

    Functions are named ``module:qualname``; indices are actuator-signal or state indices."""

    plant: str
    actuators: str
    control: str
    path: str
    distance: str | None
    """The path's closed-form distance kernel, or None (grid search on the table in F)."""
    rates: tuple[str, ...]
    """The rate laws the module can run, chosen at run time by the code in F (so runs that
    differ only in their tracking method share a module)."""
    n_ctrl: int
    n_plant: int
    nq: int
    n_act: int
    n_in: int
    scaled: bool
    """delta: every actuator signal multiplied by its gain (slots after the rate law's)."""
    limited: tuple[int, ...]
    anti_windup: tuple[tuple[int, int], ...]
    """(clipped signal, input zeroed while it pushes further out) pairs the plant declares; each
    switched on by its slot in F (1: the scenario's saturation has anti_windup)."""
    lag: tuple[int, ...]
    noise: tuple[int, ...]
    wind: tuple[int, ...]
    planar: bool
    px: int
    py: int
    alt: int
    td: int
    pz: int = -1
    """The third position state (-1: a planar plant)."""
    spatial_path: bool = False
    """A 3D plant's path gives (X, Y, Z) itself (else a planar path is lifted to the altitude in F)."""
    yaw: str | None = None
    """A 3D plant's yaw reference kernel (None: a planar plant)."""
    n_xc: int = 0
    """The controller's own states (after q in y)."""
    n_yaw: int = 0
    """Parameters of the yaw reference."""
    wind_velocity: bool = False
    """The plant takes the wind as a velocity argument (the quadrotor)."""
    delay: tuple[tuple[int, ...], ...] = ()
    """Transport delays: groups of actuator signals that share one delay (its tau in F), each
    replaced by the chain's value tau ago, read from the integrator's state history."""
    slides: bool = False
    """The path's velocity jumps (``velocity_jumps``: the corner path): where the rate law traps r
    at a jump (sigma > 0 before, < 0 after) the DP5 integrator holds it, the Filippov solution,
    as the scipy engine does (:func:`eatrun.engine.simulate._run_stepped`)."""

    @property
    def n_y(self) -> int:
        return self.nq + self.n_xc + len(self.lag) + 1

    @property
    def spatial(self) -> bool:
        """A 3D plant: the reference is (X, Y, Z, PSI)."""
        return self.yaw is not None

    def offsets(self) -> dict[str, int]:
        """Where each block of parameters starts in F (the noise and wind profiles, of a
        run-dependent length, and the path are addressed through header slots)."""
        o: dict[str, int] = {}
        k = N_HEAD
        for name, n in (("ctrl", self.n_ctrl), ("plant", self.n_plant), ("rate", 1 + MAX_RATE_PARAMS),
                        ("gain", self.n_act if self.scaled else 0), ("lo", len(self.limited)),
                        ("hi", len(self.limited)), ("aw", len(self.anti_windup)), ("lag", len(self.lag)), ("ptr", 2),
                        ("yaw", self.n_yaw), ("z", 1 if self.spatial else 0), ("delay", len(self.delay))):
            o[name] = k
            k += n
        o["end"] = k
        return o


def cache_root() -> Path:
    """Where generated kernel modules (and numba's cache of them) live: ``$EATRUN_KERNEL_CACHE``,
    else ``$XDG_CACHE_HOME/eatrun/kernels`` (``~/.cache/eatrun/kernels``)."""
    env = os.environ.get("EATRUN_KERNEL_CACHE")
    if env:
        return Path(env)
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "eatrun" / "kernels"


def _split(ref: str) -> tuple[str, str]:
    mod, name = ref.split(":")
    return mod, name


_SEARCH = '''
COARSE_STEP, COARSE_MIN, COARSE_MAX, REFINED, NEWTON_STEPS = {coarse}


@njit(error_model="numpy", _nrt=False)
def _pos(F, op, s):
    X, Y, Z = _xyz(F, op, s)
    return X[0], Y[0], Z[0]


@njit(error_model="numpy", _nrt=False)
def _node(F, j, s, table):
    """Path position at node j of the table in F (or, off the table, evaluated at s)."""
    n = int(F[F_TABLE_N])
    if table and j >= 0 and j < n:
        o = int(F[F_TABLE_OFFSET]) + STRIDE * j
        return F[o], F[o + 1], (F[o + 2] if SPATIAL else 0.0)
    return _pos(F, int(F[F_PATH_OFFSET]), s)


@njit(error_model="numpy", _nrt=False)
def _d2(F, op, s, px, py, pz):
    x, yy, zz = _pos(F, op, s)
    dx = x - px
    dy = (yy - py) if PLANAR else 0.0
    dz = (zz - pz) if SPATIAL else 0.0
    return dx * dx + dy * dy + dz * dz


@njit(error_model="numpy", _nrt=False)
def _newton(F, op, px, py, pz, lo, hi, s):
    """Safeguarded Newton on (p_des(s) - p) . p_des'(s) = 0 in [lo, hi] (bisection where a
    step leaves the bracket or D'' <= 0), as eatrun.analysis.metrics._newton."""
    for _ in range(NEWTON_STEPS):
        X, Y, Z = _xyz(F, op, s)
        ex = X[0] - px
        g = ex * X[1]
        H = X[1] * X[1] + ex * X[2]
        if PLANAR:
            ey = Y[0] - py
            g += ey * Y[1]
            H += Y[1] * Y[1] + ey * Y[2]
        if SPATIAL:
            ez = Z[0] - pz
            g += ez * Z[1]
            H += Z[1] * Z[1] + ez * Z[2]
        if g == 0.0:
            return s
        la = s if g < 0.0 else lo
        ha = s if g > 0.0 else hi
        step = s - g / H if H != 0.0 else math.nan
        sn = step if (H > 0.0 and step > la and step < ha) else 0.5 * (la + ha)
        lo, hi = la, ha
        tiny = 1e-14 * max(1.0, abs(s))
        done = abs(sn - s) <= tiny or ha - la <= tiny
        s = sn
        if done:
            break
    return s


@njit(error_model="numpy", _nrt=False)
def _grid_point(F, op, i, n, j0, base, h, lo_w, hi_w, px, py, pz, table):
    """Point i of the search: the window's ends (i = 0, n - 1) and the table's nodes between."""
    if i == 0:
        return lo_w, _d2(F, op, lo_w, px, py, pz)
    if i == n - 1:
        return hi_w, _d2(F, op, hi_w, px, py, pz)
    s = min(max(base + h * (j0 + i - 1), lo_w), hi_w)
    x, yy, zz = _node(F, j0 + i - 1, s, table)
    dx = x - px
    dy = (yy - py) if PLANAR else 0.0
    dz = (zz - pz) if SPATIAL else 0.0
    return s, dx * dx + dy * dy + dz * dz


@njit(error_model="numpy", _nrt=False)
def _grid_distance(F, px, py, pz, r, W):
    """Distance to the path over s in [r - W, r + W]: the table's nodes in the window plus its
    two ends, then the REFINED (3) lowest local minima refined between their neighbours by
    Newton (eatrun.analysis.metrics.closest_point, on the same nodes when r never falls below
    r0), in one pass without allocation."""
    op = int(F[F_PATH_OFFSET])
    k = int(min(max(math.ceil(2.0 * W / COARSE_STEP) + 1, COARSE_MIN), COARSE_MAX))
    h = 2.0 * W / (k - 1)
    table = F[F_TABLE_N] > 0.0 and abs(h - F[F_TABLE_H]) <= 1e-12 * h  # built for this window
    base = F[F_TABLE_R0] if table else r - W - h
    lo_w, hi_w = r - W, r + W
    j0 = int(math.ceil((lo_w - base) / h - 1e-12))
    n = k + 1
    inf = math.inf
    # the three best local minima so far: (value, lower neighbour, point, upper neighbour)
    d1 = d2 = d3 = inf
    l1 = l2 = l3 = c1 = c2 = c3 = u1 = u2 = u3 = 0.0
    s_a, d_a = 0.0, inf  # point i - 2
    s_b, d_b = _grid_point(F, op, 0, n, j0, base, h, lo_w, hi_w, px, py, pz, table)  # point i - 1
    for i in range(1, n + 1):
        if i < n:
            s_c, d_c = _grid_point(F, op, i, n, j0, base, h, lo_w, hi_w, px, py, pz, table)
        else:
            s_c, d_c = s_b, inf
        if d_b <= d_a and d_b <= d_c:  # point i - 1 is a local minimum
            lo = max(s_a if i > 1 else s_b, lo_w)
            hi = min(s_c if i < n else s_b, hi_w)
            if d_b < d1:
                d3, l3, c3, u3 = d2, l2, c2, u2
                d2, l2, c2, u2 = d1, l1, c1, u1
                d1, l1, c1, u1 = d_b, lo, s_b, hi
            elif d_b < d2:
                d3, l3, c3, u3 = d2, l2, c2, u2
                d2, l2, c2, u2 = d_b, lo, s_b, hi
            elif d_b < d3:
                d3, l3, c3, u3 = d_b, lo, s_b, hi
        s_a, d_a = s_b, d_b
        s_b, d_b = s_c, d_c
    best = inf
    for m in range(REFINED):
        if m == 0:
            dm, lo, c, hi = d1, l1, c1, u1
        elif m == 1:
            dm, lo, c, hi = d2, l2, c2, u2
        else:
            dm, lo, c, hi = d3, l3, c3, u3
        if dm == inf:
            break
        sc = min(max(c, lo), hi)
        for sv in (_newton(F, op, px, py, pz, lo, hi, sc), lo, hi, sc):
            d = _d2(F, op, sv, px, py, pz)
            if d < best:
                best = d
    return math.sqrt(best)
'''


def _front_lines(key: KernelKey, o: dict[str, int], at: Any) -> list[str]:
    """The generated lines from the state (``at(i)``: the text of state i) to the actuator
    signals after delta (``p0, p1, ...``): measured state, path, yaw, controller, actuators."""
    nq, nx = key.nq, key.n_xc
    ptr = o["ptr"]
    L = [f"    q = ({''.join(f'{at(i)}, ' for i in range(nq))})",
         f"    r = {at(nq + nx + len(key.lag))}"]
    if key.noise:
        L += [f"    on = int(F[{ptr}])"]
        qm = [at(i) for i in range(nq)]
        for k, i in enumerate(key.noise):
            qm[i] = f"{at(i)} + profile_value(F, on, t, {k})"
        L += [f"    qm = ({''.join(c + ', ' for c in qm)})"]
    else:
        L += ["    qm = q"]
    L += ["    op = int(F[F_PATH_OFFSET])", "    X, Y, Z = _xyz(F, op, r)"]
    ref = "X, Y, r, t"
    if key.spatial:
        L += [f"    PSI = _yaw(F, {o['yaw']}, X, Y)"]
        ref = "X, Y, Z, PSI, r, t"
    if nx:
        L += [f"    xc = ({''.join(f'{at(nq + k)}, ' for k in range(nx))})",
              f"    u, V, g, singular, dxc = _control(F, {o['ctrl']}, qm, xc, {ref})"]
    else:
        L += [f"    u, V, g, singular = _control(F, {o['ctrl']}, qm, {ref})"]
    L += ["    a = _actuators(q, u)"]
    for i in range(key.n_act):
        L.append(f"    p{i} = a[{i}] * F[{o['gain'] + i}]" if key.scaled else f"    p{i} = a[{i}]")
    return L


def kernel_source(key: KernelKey) -> str:
    """The text of the generated module of a loop structure."""
    o = key.offsets()
    refs = {"_plant": key.plant, "_actuators": key.actuators, "_control": key.control, "_path": key.path,
            **{f"_rate{i}": r for i, r in enumerate(key.rates)}}
    if key.distance is not None:
        refs["_distance"] = key.distance
    if key.spatial:
        refs["_yaw"] = key.yaw
        if not key.spatial_path:
            refs["_lift"] = "eatrun.model.paths.yaw:lift_z"
    mods = sorted({_split(r)[0] for r in refs.values()} | {
        "eatrun.util.xp", "eatrun.model.perturbations", "eatrun.model.profiles", "eatrun.engine.compiled.primitives",
        "eatrun.engine.compiled.sincos", "eatrun.engine.compiled.generate", "eatrun.engine.compiled.history"})
    digests = [f"#   {m} {hashlib.sha256(inspect.getsource(importlib.import_module(m)).encode()).hexdigest()[:16]}"
               for m in mods]
    nq, n_act, n_in = key.nq, key.n_act, key.n_in
    L: list[str] = [
        f'"""Generated by eatrun {__version__} (eatrun.engine.compiled.generate); do not edit.',
        "",
        f"{key!r}",
        '"""',
        "# the kernel functions' modules and the SHA-256 (prefix) of their source:", *digests,
        "import math",
        "import numpy as np",
        "from eatrun.engine.compiled import primitives as _primitives  # noqa: F401 (numba forms of eatrun.util.xp)",
        "from eatrun.engine.compiled.jit import njit",
        "from eatrun.engine.compiled.generate import EV_SIG, VW_SIG, RHS_SIG, F_BOUND, F_PATH_OFFSET, F_TABLE_R0, "
        "F_TABLE_N, F_TABLE_OFFSET, F_TABLE_H",
        "from eatrun.engine.compiled.history import history_at as _history_at, history_reset as _history_reset, "
        "size as _history_size",
        "from eatrun.model.perturbations import wind_force_value",
        "from eatrun.model.profiles import profile_value",
        "from eatrun.util.xp import clip",
        *(f"from {_split(r)[0]} import {_split(r)[1]} as {alias}_py" for alias, r in refs.items()),
        f"PLANAR = {key.planar}",
        f"SPATIAL = {key.spatial}",
        f"STRIDE = {3 if key.spatial else 2}  # values per node of the path-position table",
        'FASTMATH = {"contract", "arcp"}  # as the DP5 loop (eatrun.engine.compiled.integrate.DP5_FASTMATH)',
        *(f'{a} = njit(error_model="numpy", _nrt=False, inline="always")({a}_py)' for a in refs),
        "",
    ]
    L += ['@njit(error_model="numpy", _nrt=False, inline="always")', "def _xyz(F, op, r):",
          '    """The path position and its r-derivatives 0..4 (Z: a planar path lifted, or zeros)."""']
    if key.spatial and key.spatial_path:
        L += ["    return _path(F, op, r)"]
    elif key.spatial:
        L += ["    X, Y = _path(F, op, r)", f"    return X, Y, _lift(F, {o['z']})"]
    else:
        L += ["    X, Y = _path(F, op, r)", "    return X, Y, (0.0, 0.0, 0.0, 0.0, 0.0)"]
    L += ["", ""]
    if key.distance is None:
        L.append(_SEARCH.format(coarse=(COARSE_STEP, COARSE_POINTS[0], COARSE_POINTS[1], REFINED, NEWTON_STEPS)))
    L += ['@njit(error_model="numpy", _nrt=False, inline="always")', "def _rate(F, o, g, r, t, X, Y):",
          '    """The rate law whose code is F[o] (its parameters follow)."""', "    c = F[o]"]
    for i in range(len(key.rates) - 1):
        L += [f"    if c == {i}.0:", f"        return _rate{i}(F, o + 1, g, r, t, X, Y)"]
    L += [f"    return _rate{len(key.rates) - 1}(F, o + 1, g, r, t, X, Y)", "", ""]
    ptr = o["ptr"]
    nx = key.n_xc
    r_at = nq + nx + len(key.lag)
    if key.delay:
        L += ['@njit(error_model="numpy", _nrt=False, inline="always")', "def _front_d(t, yh, oh, F):",
              '    """The actuator signals after delta at time t from the state yh[oh:] (a delayed evaluation)."""',
              *_front_lines(key, o, lambda i: f"yh[oh + {i}]"),
              f"    return ({''.join(f'p{i}, ' for i in range(n_act))})", "", ""]
    L += [
        '@njit(EV_SIG, cache=True, error_model="numpy", _nrt=False, fastmath=FASTMATH)',
        "def ev(t, y, F, dy, s, H):",
        *_front_lines(key, o, lambda i: f"y[{i}]"),
    ]
    L += [f"    dy[{nq + k}] = dxc[{k}]" for k in range(nx)]
    for g, group in enumerate(key.delay):  # the chain's signals tau ago, from the state history
        tau = f"F[{o['delay'] + g}]"
        L += [f"    pd = _front_d(t - {tau}, H, _history_at(H, t - {tau}), F)"]
        L += [f"    p{i} = pd[{i}]" for i in group]
    for k, i in enumerate(key.lag):  # the lag's output replaces the signal; its state follows the input
        w = nq + nx + k
        L += [f"    dy[{w}] = (p{i} - y[{w}]) / F[{o['lag'] + k}]", f"    p{i} = y[{w}]"]
    for i in range(n_act):
        L.append(f"    c{i} = p{i}")
    lim = {i: k for k, i in enumerate(key.limited)}
    for k, (sig, inp) in enumerate(key.anti_windup):
        lo, hi = f"F[{o['lo'] + lim[sig]}]", f"F[{o['hi'] + lim[sig]}]"
        L += [f"    if F[{o['aw'] + k}] != 0.0 and ((p{sig} >= {hi} and p{inp} > 0.0) or "
              f"(p{sig} <= {lo} and p{inp} < 0.0)):",
              f"        c{inp} = 0.0"]
    for i, k in lim.items():
        L.append(f"    c{i} = clip(c{i}, F[{o['lo'] + k}], F[{o['hi'] + k}])")
    applied = f"({''.join(f'c{i}, ' for i in range(n_act))})"
    if key.wind_velocity:
        if key.wind:
            L += [f"    ow = int(F[{ptr + 1}])",
                  "    wv = (wind_force_value(F, ow, t, 0, 3), wind_force_value(F, ow, t, 1, 3), "
                  "wind_force_value(F, ow, t, 2, 3))"]
        else:
            L += ["    wv = (0.0, 0.0, 0.0)"]
        L.append(f"    d = _plant(F, {o['plant']}, q, {applied}, wv)")
    else:
        L.append(f"    d = _plant(F, {o['plant']}, q, {applied})")
    for i in range(nq):
        L.append(f"    dy[{i}] = d[{i}]")
    if key.wind and not key.wind_velocity:
        L.append(f"    ow = int(F[{ptr + 1}])")
        for j, i in enumerate(key.wind):
            L.append(f"    dy[{i}] += wind_force_value(F, ow, t, {j}, {len(key.wind)}) * F[ow]")
    if key.distance is None:
        dist = "    dp = _grid_distance(F, px, py, pz, r, W)"
    elif key.spatial:  # a planar path at constant altitude: the planar distance and the height above it
        dist = (f"    dxy = _distance(F, op, px, py, r, W, PLANAR)\n"
                f"    dz = pz - F[{o['z']}]\n"
                "    dp = math.sqrt(dxy * dxy + dz * dz)")
    else:
        dist = "    dp = _distance(F, op, px, py, r, W, PLANAR)"
    L += [
        f"    sigma = _rate(F, {o['rate']}, g, r, t, X, Y)",
        f"    dy[{r_at}] = sigma",
        "    s[0], s[1], s[2], s[3], s[4], s[5] = V, g, sigma, X[0], Y[0], Z[0]",
        *(f"    s[{S_U + i}] = u[{i}]" for i in range(n_in)),
        *(f"    s[{S_APRE + i}], s[{S_A + i}] = p{i}, c{i}" for i in range(n_act)),
        "    return 1 if singular else 0",
        "",
        "",
        '@njit(VW_SIG, cache=True, error_model="numpy", _nrt=False)',
        "def vw(F, px, py, pz, r, W, rs):",
        "    op = int(F[F_PATH_OFFSET])",
        dist,
        "    X, Y, Z = _xyz(F, op, rs)",
        "    return dp, X[0], Y[0], Z[0]",
        "",
        "",
        '@njit(cache=True, error_model="numpy")  # compiled at its first call: a sweep never needs it',
        "def rhs(t, y, F, G):",
        '    """dy/dt for LSODA; a state that is non-finite or beyond the bound, or a non-finite',
        '    dy/dt, gives dy/dt = 0 and lowers G[0] to the time it happened."""',
        "    n = y.shape[0]",
        "    dy = np.zeros(n)",
        "    for i in range(n):",
        "        if not abs(y[i]) <= F[F_BOUND]:",
        "            if t < G[0]:",
        "                G[0] = t",
        "            return dy",
        f"    s = np.empty({N_S})",
        "    H = np.zeros(_history_size(n, 0))  # no history: a delay loop's rhs is refused (batch.rhs_function)",
        "    _history_reset(H, math.inf, y)",
        "    ev(t, y, F, dy, s, H)",
        "    for i in range(n):",
        "        if not math.isfinite(dy[i]):",
        "            if t < G[0]:",
        "                G[0] = t",
        "            dy[:] = 0.0",
        "            break",
        "    return dy",
        "",
    ]
    return "\n".join(L)


PACKAGE = "eatrun_kernels"
"""The package the generated modules are imported as (a folder under :func:`cache_root`)."""

_LOADED: dict[KernelKey, ModuleType] = {}
_LOCK = threading.Lock()


def memoized(cache: dict[KernelKey, ModuleType], lock: Any, key: KernelKey,
             make: Any) -> ModuleType:
    """``cache[key]``, made by ``make()`` under ``lock`` the first time (once across threads)."""
    mod = cache.get(key)
    if mod is None:
        with lock:
            mod = cache.get(key)
            if mod is None:
                mod = cache[key] = make()
    return mod


def load(key: KernelKey) -> ModuleType:
    """The generated module of ``key``: written (atomically) and imported if need be."""
    def make() -> ModuleType:
        from eatrun.engine.compiled.primitives import register_helpers

        register_helpers()
        return import_source("k", kernel_source(key))

    return memoized(_LOADED, _LOCK, key, make)


def import_source(prefix: str, text: str) -> ModuleType:
    """The module of source ``text``, written (atomically, if not there yet) as
    ``{prefix}_<hash of text>.py`` in :data:`PACKAGE` under :func:`cache_root`, and imported."""
    name = f"{prefix}_" + hashlib.sha256(text.encode()).hexdigest()[:24]
    root = cache_root()
    folder = root / PACKAGE
    folder.mkdir(parents=True, exist_ok=True)
    init = folder / "__init__.py"
    if not init.exists():
        init.write_text('"""eatrun\'s generated kernel modules (see eatrun.engine.compiled.generate)."""\n')
    path = folder / f"{name}.py"
    if not path.exists():
        tmp = folder / f".{name}.{os.getpid()}.{threading.get_ident()}.tmp"
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)  # atomic: another process may be writing the same file
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    importlib.invalidate_caches()
    return importlib.import_module(f"{PACKAGE}.{name}")


__all__ = ["EV_SIG", "VW_SIG", "RHS_SIG", "H_NAMES", "N_HEAD", "N_I", "N_S", "KernelKey", "cache_root", "import_source", "memoized",
           "kernel_source", "load"]
