"""Summary metrics of a run, computed once here from a :class:`SimulationResult`.

Every table, CSV, MCAP ``/metrics`` message and report uses :func:`compute_metrics`.
Three views of the position error (m), each over the output samples:

- the **error** ||p - p_des(r)||, against the reference at the method's own path parameter r
  (the keys without a prefix, which the claims use);
- the **path error**, the distance from p to the path as a geometric curve: the closest point
  p_des(r_path) with r_path searched in a window [r - w, r + w] along the path around the
  method's r (:func:`closest_point`; w is ``metrics.path_search``, by default the whole curve,
  :func:`eatrun.model.paths.default_path_search`). On the paper's sine path, a segment flown back
  and forth, it is the distance to that segment;
- the **schedule error** ||p - p_des(r_sched)||, r_sched = r(0) + (t - t_start): where the
  reference is at time t, the error trajectory tracking (TT) is judged by (for TT it equals the
  error).

Definitions (units in brackets):

- ``iae`` [m s], ``ise`` [m^2 s]: integral of the error and of its square (trapezoid rule).
- ``max_error``, ``final_error`` [m]: largest and last error.
- ``convergence_time`` [s]: first time after which the error stays below ``metrics.tolerance``
  until the end; null if the last sample is not below it or the run did not complete.
- ``settled`` [bool]: the run completed and the error stayed below the tolerance over at least
  its last ``metrics.hold_time`` seconds (t_end - convergence_time >= hold_time).
- ``V_initial``, ``V_final`` [V's units]: the controller's Lyapunov function at the first and last
  samples; ``time_to_1pct_V`` [s]: first time V < 0.01 V(0) (null if never or V(0) = 0).
- ``final_r`` [s of reference], ``final_r_minus_t`` [s], ``sigma_min``, ``sigma_max`` [-].
- ``path_iae`` [m s], ``path_rms``, ``path_max_error``, ``path_final_error`` [m]: the path error's
  integral, root mean square (sqrt of its squared integral over t_end - t_start), largest and
  last value; ``schedule_iae``, ``schedule_rms``, ``schedule_max_error``, ``schedule_final_error``
  likewise for the schedule error; ``max_abs_r_minus_t`` [s]: max |r - t|.
- ``time_to_complete`` [s]: for a path with an end (``duration``: waypoints, arc, corner, a line
  with ``length``), the first time r >= duration with the position within ``metrics.tolerance``
  of the end point p_des(duration); null if that never happens or the path has no end.
- with ``metrics.window: [t0, t1]``: ``window_rms``, ``window_max_error`` of the error,
  ``path_window_rms``, ``path_window_max_error``, ``schedule_window_rms``,
  ``schedule_window_max_error`` over the samples with t0 <= t <= t1 (rms: trapezoid rule over
  those samples; null when the window holds no sample).
- ``saturation_time`` [s]: time during which any saturated signal is being clipped (samples
  clipped x output_dt); ``saturation_time_by_signal`` per signal.
- ``peak_inputs``: max |u| of each demanded input, before any perturbation.
- Plants with y: ``min_y`` [m]; with z (the quadrotor's altitude): ``min_z`` [m]; PVTOL: ``max_T_d``, ``min_T_d`` [N] (the commanded-thrust state).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from eatrun.engine.simulate import SimulationResult
from eatrun.model.paths.extent import COARSE_POINTS, COARSE_STEP, NEWTON_STEPS, REFINED, default_path_search, path_end
from eatrun.util.xp import ARRAY

DEFAULT_HOLD_TIME = 0.5
"""s: ``metrics.hold_time`` when not given."""

_CHUNK = 1 << 18
"""Grid points evaluated per batch (bounds the memory of long runs)."""


def _f(x: Any) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def position_error(res: SimulationResult) -> dict[str, np.ndarray]:
    """e_x, e_y, ... = position minus the reference position at r, over the samples."""
    names = res.loop.plant.position_names
    flat = res.signals.ref
    out = {}
    for k, name in enumerate(names):
        q = res.signals.q[res.loop.plant.state_names.index(name)]
        out[f"e_{name}"] = np.asarray(q - flat[k][0], dtype=float) * np.ones_like(res.t)
    return out


def clipped_mask(res: SimulationResult) -> dict[str, np.ndarray]:
    """Per saturated actuator signal, True where the applied value differs from the demanded one."""
    out = {}
    names = res.loop.plant.actuator_names
    for w in res.loop.sat:
        for i, _, _ in w.limits:
            pre = np.broadcast_to(res.signals.a_pre[i], res.t.shape)
            app = np.broadcast_to(res.signals.a[i], res.t.shape)
            out[names[i]] = pre != app
        for _, j, _, _ in w.anti_windup:
            pre = np.broadcast_to(res.signals.a_pre[j], res.t.shape)
            app = np.broadcast_to(res.signals.a[j], res.t.shape)
            out[names[j]] = out.get(names[j], np.zeros(res.t.shape, bool)) | (pre != app)
    return out


# --------------------------------------------------------------------------- the path as a curve


def _positions(path: Any, s: np.ndarray, dims: int, order: int = 0) -> list[tuple[np.ndarray, ...]]:
    """[(p_k(s), p_k'(s), ...) for each of the first ``dims`` coordinates], as arrays of s's shape."""
    flat = path.flat(s, order, ARRAY)
    return [tuple(np.broadcast_to(np.asarray(v, dtype=float), s.shape) for v in flat[k]) for k in range(dims)]


def _sq_dist(path: Any, s: np.ndarray, pos: list[np.ndarray]) -> np.ndarray:
    """|p - p_des(s)|^2 over the coordinates in ``pos`` (each broadcast against s)."""
    P = _positions(path, s, len(pos))
    return sum((P[k][0] - pos[k]) ** 2 for k in range(len(pos)))


def _line_closest(path: Any, pos: list[np.ndarray], r: np.ndarray, w: float) -> np.ndarray:
    """The exact closest parameter on a line, clamped to [r - w, r + w]."""
    v = tuple(path.config.velocity)[: len(pos)]
    p0 = tuple(path.config.start)[: len(pos)]
    v2 = sum(c * c for c in v)
    if v2 == 0.0:
        return r.copy()
    s = sum((pos[k] - p0[k]) * v[k] for k in range(len(pos))) / v2
    return np.clip(s, r - w, r + w) if math.isfinite(w) else s


def _sine_closest(path: Any, pos: list[np.ndarray], r: np.ndarray, w: float) -> np.ndarray:
    """The exact closest parameter on the sine path (the segment |x - x0| <= A flown back and
    forth), within [r - w, r + w].

    D(s) = (u - A sin(omega s))^2 + v^2 (u, v: the position relative to (x0, y0) along and across
    the path's axis) is least, over every s, where sin(omega s) = clip(u / A, -1, 1); of those
    roots the one nearest r is taken (two of them are equally near the position whenever the
    window holds both: the robot's own passage is the meaningful one, and its tangent gives
    the cross-track sign). Elsewhere D has no interior minimum (its other critical points, the
    far turning points, are maxima), so a window holding no root has its least D at an end."""
    c = path.config
    A, om = float(c.amplitude), float(c.omega)
    along = 0 if c.axis == "x" else 1
    if along >= len(pos) or A == 0.0:  # the path's coordinate is constant where the plant sees it
        return r.copy()
    u = pos[along] - float(c.offset[along])
    lo, hi = r - w, r + w
    b1 = np.arcsin(np.clip(u / A, -1.0, 1.0))
    best = np.full(r.shape, np.nan)
    gap = np.full(r.shape, np.inf)
    two_pi = 2.0 * math.pi
    for b in (b1, math.pi - b1):  # the two branches of the roots: b + 2 pi k
        s = (b + two_pi * np.round((om * r - b) / two_pi)) / om  # the branch's root nearest r
        inside = (s >= lo) & (s <= hi) & (np.abs(s - r) < gap)
        best = np.where(inside, s, best)
        gap = np.where(inside, np.abs(s - r), gap)
    none = np.isnan(best)
    if none.any():  # no root in the window: the nearer end
        d_lo, d_hi = _sq_dist(path, lo, pos), _sq_dist(path, hi, pos)
        best = np.where(none, np.where(d_hi < d_lo, hi, lo), best)
    return best


def _polyline_closest(path: Any, pos: list[np.ndarray], r: np.ndarray, w: float) -> np.ndarray:
    """The exact closest parameter on a corner path (straight pieces, the first and the last
    extended as lines), within [r - w, r + w]: the best clamped projection over the pieces."""
    t = path.corner_times
    pts = path.config.points
    n_seg = len(pts) - 1
    rows = [(t[i], pts[i][0], pts[i][1], (pts[i + 1][0] - pts[i][0]) / (t[i + 1] - t[i]),
             (pts[i + 1][1] - pts[i][1]) / (t[i + 1] - t[i])) for i in range(n_seg)]
    best_d = np.full(r.shape, np.inf)
    best_s = r.copy()
    for i, (t0, x0, y0, vx, vy) in enumerate(rows):
        lo = np.maximum(-np.inf if i == 0 else t[i], r - w)
        hi = np.minimum(np.inf if i == n_seg - 1 else t[i + 1], r + w)
        p0, v = (x0, y0)[: len(pos)], (vx, vy)[: len(pos)]
        v2 = sum(c * c for c in v)
        s = t0 + (sum((pos[k] - p0[k]) * v[k] for k in range(len(pos))) / v2 if v2 > 0 else 0.0)
        s = np.minimum(np.maximum(s, lo), hi)
        d = sum((p0[k] + v[k] * (s - t0) - pos[k]) ** 2 for k in range(len(pos)))
        better = (lo <= hi) & (d < best_d)
        best_d = np.where(better, d, best_d)
        best_s = np.where(better, s, best_s)
    return best_s


def closest_point(path: Any, pos: tuple[np.ndarray, ...] | list[np.ndarray], r: np.ndarray,
                  half_width: float) -> tuple[np.ndarray, np.ndarray]:
    """Distance from positions to the path, and the parameter of the closest point.

    The closest point is searched over s in [r - half_width, r + half_width] (one window per
    sample). A line is projected exactly, and so is the sine path (the segment it flies back
    and forth: :func:`_sine_closest`). Any other path: a coarse grid over the window (nodes
    of one uniform grid over the whole run, spacing :data:`COARSE_STEP` within
    :data:`COARSE_POINTS` points per window, the path evaluated once per node; the window's
    two ends added), then each of the :data:`REFINED` lowest local minima of the grid is
    refined between its grid neighbours by safeguarded Newton steps on dD/ds = 0 (bisection
    where a step would leave the bracket or D'' <= 0, as at a polyline's corner); the lowest
    refined one (or bracket end) wins.

    Parameters
    ----------
    path
        A path object (:mod:`eatrun.paths`).
    pos
        The position coordinates (m), one array of shape (n,) per coordinate (x, then y for a
        planar plant; x only for the one-state system, which sees the path's x only).
    r
        (n,) the method's path parameter at each sample (units of r).
    half_width
        w, units of r; infinite only for a line.

    Returns
    -------
    distance, r_path
        (n,) distance to the path (m) and the parameter of its closest point.
    """
    r = np.asarray(r, dtype=float)
    pos = [np.asarray(p, dtype=float) for p in pos]
    n, dims = r.shape[0], len(pos)
    base = getattr(path, "base", path)  # a 3D plant's reference: its path, lifted to a constant z if planar
    form = getattr(base, "closest_point_form", None)  # a line or straight pieces: exact
    if form in ("line", "polyline", "sine"):
        own = pos if getattr(base, "dims", 2) == 3 else pos[:2]  # at constant z the planar projection is exact
        closest = {"line": _line_closest, "polyline": _polyline_closest, "sine": _sine_closest}[form]
        s = closest(base, own, r, half_width)
        return np.sqrt(_sq_dist(path, s, pos)), s
    if not math.isfinite(half_width):
        raise ValueError(f"the closest-point search on a {type(path).__name__} needs a finite window")
    if n == 0:
        return np.zeros(0), np.zeros(0)
    w = float(half_width)
    k = int(min(max(math.ceil(2.0 * w / COARSE_STEP) + 1, COARSE_POINTS[0]), COARSE_POINTS[1]))
    h = 2.0 * w / (k - 1)
    base = float(np.min(r)) - w - h
    n_nodes = int(math.ceil((float(np.max(r)) - float(np.min(r)) + 2.0 * w) / h)) + 4
    nodes = base + h * np.arange(n_nodes)
    table = [c[0] for c in _positions(path, nodes, dims)]
    m = min(REFINED, k)
    per = max(1, _CHUNK // k)
    arange = np.arange(k - 1)  # k - 1 nodes from the first one >= r - w all lie below r + w
    lo, hi, centre, real = (np.empty((n, m)) for _ in range(4))
    for a in range(0, n, per):  # the coarse grid, a chunk of samples at a time
        b = min(a + per, n)
        rc = r[a:b]
        lo_w, hi_w = rc - w, rc + w
        pc = [p[a:b] for p in pos]
        j0 = np.ceil((lo_w - base) / h - 1e-12).astype(np.int64)
        idx = np.minimum(j0[:, None] + arange[None, :], n_nodes - 1)
        S = np.concatenate([lo_w[:, None], np.clip(nodes[idx], lo_w[:, None], hi_w[:, None]), hi_w[:, None]], axis=1)
        D = np.empty(S.shape)
        D[:, 1:-1] = sum((table[c][idx] - pc[c][:, None]) ** 2 for c in range(dims))
        D_ends = _sq_dist(path, np.concatenate([lo_w, hi_w]), [np.concatenate([p, p]) for p in pc]).reshape(2, -1)
        D[:, 0], D[:, -1] = D_ends[0], D_ends[1]
        inf = np.full((b - a, 1), np.inf)
        left = np.concatenate([inf, D[:, :-1]], axis=1)
        right = np.concatenate([D[:, 1:], inf], axis=1)
        local = np.where((D <= left) & (D <= right), D, np.inf)
        cand = np.argpartition(local, m - 1, axis=1)[:, :m]
        jl = np.maximum(cand - 1, 0)
        jr = np.minimum(cand + 1, S.shape[1] - 1)
        lo[a:b] = np.maximum(np.take_along_axis(S, jl, axis=1), lo_w[:, None])
        hi[a:b] = np.minimum(np.take_along_axis(S, jr, axis=1), hi_w[:, None])
        centre[a:b] = np.clip(np.take_along_axis(S, cand, axis=1), lo[a:b], hi[a:b])
        real[a:b] = np.isfinite(np.take_along_axis(local, cand, axis=1))
    lo, hi, centre = lo.ravel(), hi.ravel(), centre.ravel()
    pm = [np.repeat(p, m) for p in pos]
    s_ref = _newton(path, pm, lo.copy(), hi.copy(), centre.copy(), real.ravel() > 0)
    pts = np.stack([s_ref, lo, hi, centre], axis=1)  # (n * m, 4)
    vals = _sq_dist(path, pts, [p[:, None] for p in pm])
    vals[~(real.ravel() > 0)] = np.inf  # fewer local minima than REFINED: the rest are no candidates
    pts, vals = pts.reshape(n, 4 * m), vals.reshape(n, 4 * m)
    j = np.argmin(vals, axis=1)
    r_path = np.take_along_axis(pts, j[:, None], axis=1)[:, 0]
    dist = np.sqrt(np.take_along_axis(vals, j[:, None], axis=1)[:, 0])
    return dist, r_path




def _newton(path: Any, pos: list[np.ndarray], lo: np.ndarray, hi: np.ndarray, s: np.ndarray,
            todo: np.ndarray) -> np.ndarray:
    """Safeguarded Newton on f'(s) = (p_des(s) - p) . p_des'(s) = 0 in [lo, hi], for the
    elements where ``todo`` is set (the others keep s).

    The bracket keeps the side where f' changes sign (f' < 0: the minimum is to the right);
    a Newton step that leaves it, or a non-positive f'', is replaced by bisection."""
    active = np.flatnonzero(todo)
    for _ in range(NEWTON_STEPS):
        if not active.size:
            break
        sa = s[active]
        P = _positions(path, sa, len(pos), order=2)
        e = [P[c][0] - pos[c][active] for c in range(len(pos))]
        g = sum(e[c] * P[c][1] for c in range(len(pos)))
        H = sum(P[c][1] * P[c][1] + e[c] * P[c][2] for c in range(len(pos)))
        la = np.where(g < 0.0, sa, lo[active])
        ha = np.where(g > 0.0, sa, hi[active])
        with np.errstate(divide="ignore", invalid="ignore"):
            step = sa - g / H
        ok = (H > 0.0) & (step > la) & (step < ha)
        sn = np.where(g == 0.0, sa, np.where(ok, step, 0.5 * (la + ha)))
        lo[active], hi[active], s[active] = la, ha, sn
        tiny = 1e-14 * np.maximum(1.0, np.abs(sa))
        done = (g == 0.0) | (np.abs(sn - sa) <= tiny) | (ha - la <= tiny)
        active = active[~done]
    return s


def signed_cross_track(path: Any, pos: list[np.ndarray], r_path: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """The path error with a sign: for a planar path, + where the position is left of the
    direction of travel (increasing r) at the closest point, the sign of t x (p - p_des(r_path))
    with t the tangent dp_des/dr (or, where it vanishes, as at the sine's turning points, the
    second derivative: the direction the reference leaves in); for a one-coordinate plant,
    x - x_des(r_path)."""
    P = _positions(path, r_path, len(pos), order=2)
    if len(pos) == 1:
        return pos[0] - P[0][0]
    ex, ey = pos[0] - P[0][0], pos[1] - P[1][0]
    tx, ty = P[0][1], P[1][1]
    small = tx * tx + ty * ty <= 1e-24
    tx, ty = np.where(small, P[0][2], tx), np.where(small, P[1][2], ty)
    cross = tx * ey - ty * ex
    return np.where(cross < 0.0, -dist, dist)


@dataclass(frozen=True)
class ErrorSeries:
    """The three error views over the samples (see the module docstring)."""

    e: np.ndarray
    """||p - p_des(r)||, m."""
    e_path: np.ndarray
    """Signed distance to the path (left of travel +; one coordinate: x - x_des(r_path)), m."""
    r_path: np.ndarray
    """Parameter of the closest point, units of r."""
    e_sched: dict[str, np.ndarray]
    """``e_sched_x``, ``e_sched_y``: position minus p_des(r_sched), m."""
    r_sched: np.ndarray
    """r(0) + (t - t_start), units of r."""
    path_search: float
    """Half-width of the closest-point search used, units of r."""

    @property
    def path(self) -> np.ndarray:
        """|e_path|, m."""
        return np.abs(self.e_path)

    @property
    def schedule(self) -> np.ndarray:
        """||e_sched||, m."""
        return np.sqrt(sum(v * v for v in self.e_sched.values()))


def error_series(res: SimulationResult, path_search: float | None = None) -> ErrorSeries:
    """The error, path error and schedule error of a run over its samples.

    Parameters
    ----------
    res
        The run.
    path_search
        Half-width of the closest-point search (units of r); None: :func:`default_path_search`.
    """
    loop = res.loop
    plant = loop.plant
    t = res.t
    errs = position_error(res)
    e = np.sqrt(sum(v * v for v in errs.values()))
    pos = [np.array(np.broadcast_to(np.asarray(res.y[plant.state_names.index(n)], float), t.shape))
           for n in plant.position_names]
    r = np.asarray(res.y[-1], dtype=float)
    w = default_path_search(loop.path) if path_search is None else float(path_search)
    if len(t):
        dist, r_path = closest_point(loop.path, pos, r, w)
        e_path = signed_cross_track(loop.path, pos, r_path, dist)
        r_sched = r[0] + (t - t[0])
        P = _positions(loop.path, r_sched, len(pos))
        e_sched = {f"e_sched_{n}": pos[k] - P[k][0] for k, n in enumerate(plant.position_names)}
    else:
        e_path = r_path = r_sched = np.zeros(0)
        e_sched = {f"e_sched_{n}": np.zeros(0) for n in plant.position_names}
    return ErrorSeries(e=e, e_path=e_path, r_path=r_path, e_sched=e_sched, r_sched=r_sched, path_search=w)


def _integrals(v: np.ndarray, t: np.ndarray) -> tuple[float | None, float | None]:
    """(integral of v, rms = sqrt(integral of v^2 / span)) by the trapezoid rule; one sample:
    (0, |v|); none: (None, None)."""
    if len(t) == 0:
        return None, None
    if len(t) == 1:
        return 0.0, _f(abs(v[0]))
    span = float(t[-1] - t[0])
    return _f(np.trapezoid(v, t)), _f(math.sqrt(float(np.trapezoid(v * v, t)) / span)) if span > 0 else None


def _option(options: Any, name: str, default: Any) -> Any:
    return getattr(options, name, default) if options is not None else default


def compute_metrics(res: SimulationResult, tolerance: Any, series: ErrorSeries | None = None) -> dict[str, Any]:
    """Every metric of a run (see the module docstring).

    Parameters
    ----------
    res
        The run.
    tolerance
        The scenario's ``metrics`` section (tolerance in m, hold_time in s, window [t0, t1] s,
        path_search in units of r), or just the tolerance (m; the other options at their
        defaults).
    series
        The run's :func:`error_series`, if already computed (with the same path_search).
    """
    options = None if isinstance(tolerance, (int, float)) else tolerance
    tol = float(tolerance) if options is None else float(options.tolerance)
    hold = float(_option(options, "hold_time", DEFAULT_HOLD_TIME))
    window = _option(options, "window", None)
    if series is None:
        series = error_series(res, _option(options, "path_search", None))
    t = res.t
    e = series.e
    V = np.broadcast_to(np.asarray(res.signals.V, float), t.shape)
    sigma = np.broadcast_to(np.asarray(res.signals.sigma, float), t.shape)
    r = res.y[-1]
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    m: dict[str, Any] = {
        "status": res.status,
        "message": res.message,
        "t_end": _f(t[-1]),
        "t_event": res.t_event,
        "iae": _f(np.trapezoid(e, t)) if len(t) > 1 else 0.0,
        "ise": _f(np.trapezoid(e * e, t)) if len(t) > 1 else 0.0,
        "max_error": _f(np.max(e)),
        "final_error": _f(e[-1]),
    }
    above = np.nonzero(~(e < tol))[0]
    if res.status != "completed" or (len(above) and above[-1] == len(t) - 1):
        conv = None
    else:
        conv = float(t[above[-1] + 1]) if len(above) else float(t[0])
    m["convergence_time"] = conv
    m["settled"] = conv is not None and float(t[-1]) - conv >= hold - 1e-9 * max(1.0, abs(float(t[-1])))
    m["V_initial"] = _f(V[0])
    m["V_final"] = _f(V[-1])
    below = np.nonzero(V < 0.01 * V[0])[0] if V[0] > 0 else np.array([], int)
    m["time_to_1pct_V"] = float(t[below[0]]) if len(below) else None
    m["final_r"] = _f(r[-1])
    m["final_r_minus_t"] = _f(r[-1] - t[-1])
    m["sigma_min"] = _f(np.min(sigma))
    m["sigma_max"] = _f(np.max(sigma))
    for prefix, v in (("path", series.path), ("schedule", series.schedule)):
        iae, rms = _integrals(v, t)
        m[f"{prefix}_iae"] = iae
        m[f"{prefix}_rms"] = rms
        m[f"{prefix}_max_error"] = _f(np.max(v))
        m[f"{prefix}_final_error"] = _f(v[-1])
    m["max_abs_r_minus_t"] = _f(np.max(np.abs(r - t)))
    m["time_to_complete"] = time_to_complete(res, tol)
    if window is not None:
        t0, t1 = float(window[0]), float(window[1])
        eps = 1e-9 * max(1.0, abs(t1))
        inside = (t >= t0 - eps) & (t <= t1 + eps)
        tw = t[inside]
        for prefix, v in (("", e), ("path_", series.path), ("schedule_", series.schedule)):
            vw = v[inside]
            m[f"{prefix}window_rms"] = _integrals(vw, tw)[1]
            m[f"{prefix}window_max_error"] = _f(np.max(vw)) if len(vw) else None
    clipped = clipped_mask(res)
    any_clip = np.zeros(t.shape, bool)
    for v in clipped.values():
        any_clip |= v
    m["saturation_time"] = float(np.count_nonzero(any_clip) * dt)
    m["saturation_time_by_signal"] = {k: float(np.count_nonzero(v) * dt) for k, v in clipped.items()}
    m["peak_inputs"] = {n: _f(np.max(np.abs(np.broadcast_to(u, t.shape))))
                        for n, u in zip(res.loop.plant.input_names, res.signals.u)}
    names = res.loop.plant.state_names
    if "y" in names:
        m["min_y"] = _f(np.min(res.y[names.index("y")]))
    if "z" in names:
        m["min_z"] = _f(np.min(res.y[names.index("z")]))
    if "T_d" in names:
        m["max_T_d"] = _f(np.max(res.y[names.index("T_d")]))
        m["min_T_d"] = _f(np.min(res.y[names.index("T_d")]))
    m["nfev"] = res.nfev
    m["n_steps"] = res.n_steps
    return m


def time_to_complete(res: SimulationResult, tolerance: float) -> float | None:
    """First sample time with r >= the path's duration (to 1e-9 relative) and the position
    within ``tolerance`` (m) of the end point; None if never or the path has no end."""
    plant = res.loop.plant
    end = path_end(res.loop.path, len(plant.position_names))
    if end is None or not len(res.t):
        return None
    duration, point = end
    d2 = sum((np.asarray(res.y[plant.state_names.index(n)], float) - point[k]) ** 2
             for k, n in enumerate(plant.position_names))
    done = (res.y[-1] >= duration - 1e-9 * max(1.0, abs(duration))) & (d2 <= tolerance * tolerance)
    hit = np.flatnonzero(done)
    return float(res.t[hit[0]]) if len(hit) else None
