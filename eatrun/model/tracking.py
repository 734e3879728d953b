"""Tracking methods: rate laws sigma = dr/dt for the path parameter (paper, Section 2).

Every law sees only the controller's g = <dV/de, dh_e/dq_des f_des> (see
:class:`eatrun.model.base.ControlOutput`), r and t, so it works with every controller:

TT     sigma = 1                                   (r = t + r0)
NDEAT  sigma = 1 + e_sigma, e_sigma = -k_sigma g             (Lemma 1, Remark 2)
SDEAT  sigma = 1 - k_sigma (g + a_rt (r - t))                (Lemma 2, V2 = V + a_rt (r-t)^2/2)

With e_sigma chosen this way, dV/dt (NDEAT) and dV2/dt (SDEAT) gain a term
-k_sigma g^2 resp. -k_sigma (g + a_rt (r-t))^2 <= 0 over TT's. sigma may be negative during a
large transient (the reference walks back towards the robot): that is allowed.

Units: k_sigma in 1/(unit of g * s) so that sigma is dimensionless; a_rt in units of V per
(unit r)^2 (m^2/s^2 for the PVTOL, as printed). Adding a method: a class with ``sigma`` and a
registry line at the bottom; its equation is a kernel function ``<name>_sigma(p, o, g, r, t, X, Y)``
of its parameters (``params``), written once for every engine (convention:
:mod:`eatrun.model.paths.analytic`). A rate law that needs more than g (the PF projection) sets
``uses_loop = True`` and provides ``sigma_loop(loop, q, r, t, ref, out, dq, xp)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from eatrun.model.base import ControlOutput
from eatrun.util.registry import Registry


# ----------------------------------------------------------------------------------- kernel functions
# sigma(p, o, g, r, t, X, Y), written once (convention: eatrun.model.paths.analytic).


def tt_sigma(p: Any, o: int, g: Any, r: Any, t: Any, X: Any, Y: Any) -> Any:
    return 1.0 + 0.0 * g


def ndeat_sigma(p: Any, o: int, g: Any, r: Any, t: Any, X: Any, Y: Any) -> Any:
    """sigma = 1 - k_sigma g; p[o] = k_sigma."""
    return 1.0 - p[o] * g


def sdeat_sigma(p: Any, o: int, g: Any, r: Any, t: Any, X: Any, Y: Any) -> Any:
    """sigma = 1 - k_sigma (g + a_rt (r - t)); p[o:o + 2] = (k_sigma, a_rt)."""
    return 1.0 - p[o] * (g + p[o + 1] * (r - t))


@dataclass(frozen=True)
class TT:
    """Trajectory tracking: r advances with time."""

    name: ClassVar[str] = "tt"
    k_sigma: float = 0.0
    a_rt: float = 0.0
    kernel: ClassVar[Any] = staticmethod(tt_sigma)

    @property
    def params(self) -> tuple[float, ...]:
        return ()

    def sigma(self, out: ControlOutput, r: Any, t: Any, ref: Any, xp: Any) -> Any:
        return tt_sigma((), 0, out.g, r, t, ref[0], ref[1])


@dataclass(frozen=True)
class NDEAT:
    """Non-deterministic error adaptive tracking, sigma = 1 - k_sigma g."""

    name: ClassVar[str] = "ndeat"
    k_sigma: float = 1.0
    a_rt: float = 0.0
    kernel: ClassVar[Any] = staticmethod(ndeat_sigma)

    @property
    def params(self) -> tuple[float, ...]:
        return (self.k_sigma,)

    def sigma(self, out: ControlOutput, r: Any, t: Any, ref: Any, xp: Any) -> Any:
        return ndeat_sigma(self.params, 0, out.g, r, t, ref[0], ref[1])


@dataclass(frozen=True)
class SDEAT:
    """Soft deterministic error adaptive tracking, sigma = 1 - k_sigma (g + a_rt (r - t))."""

    name: ClassVar[str] = "sdeat"
    k_sigma: float = 1.0
    a_rt: float = 1.0
    kernel: ClassVar[Any] = staticmethod(sdeat_sigma)

    @property
    def params(self) -> tuple[float, ...]:
        return (self.k_sigma, self.a_rt)

    def sigma(self, out: ControlOutput, r: Any, t: Any, ref: Any, xp: Any) -> Any:
        return sdeat_sigma(self.params, 0, out.g, r, t, ref[0], ref[1])


METHODS: Registry[type] = Registry("tracking method")
METHODS.register("tt", TT, "trajectory tracking, sigma = 1")
METHODS.register("ndeat", NDEAT, "non-deterministic EAT, sigma = 1 - k_sigma g")
METHODS.register("sdeat", SDEAT, "soft deterministic EAT, sigma = 1 - k_sigma (g + a_rt (r - t))")


class ProjectionUndefined(ArithmeticError):
    """The path-following projection has no unique, continuous minimiser at this instant.

    An ``ArithmeticError`` so the simulator ends the run; ``status`` names how it ended.
    """

    status = "projection_undefined"


@dataclass(frozen=True)
class PF:
    """Path following by projection (the baseline of the paper's Remark 3).

    r(t) is the local minimiser of a distance between the robot and the reference point
    q_des(r): ``metric: lyapunov`` uses the controller's V(q, r) (so the projection uses the same
    error as the controller), ``metric: distance`` the position error |p - p_des(r)|^2 / 2 (for
    the unicycle, the closest point). With G(q, r) = dD/dr (for ``lyapunov`` G is the
    controller's g: g = <dV/de, dh_e/dq_des f_des> = dV/dr), the minimiser is G = 0 with
    dG/dr > 0, and r follows it continuously:

        sigma = -(dG/dq . q' + k_pf G) / (dG/dr),

    so G decays as exp(-k_pf t) from any small drift. r(0) is found by a bounded local search
    around ``initial.r0`` (see :meth:`initial_r`). The projection is undefined (the run ends with
    status ``projection_undefined`` and the time) where dG/dr <= curvature_min * D / window^2
    (no strict minimum: e.g. the centre of a circle, every point equidistant), or where a point
    of another basin within ``window`` of r is as close (see :meth:`check`): the minimiser is
    not unique or would jump (the robot is outside the path's tube). ``window`` must stay below
    half the period of a closed path (the same point one lap later is another basin).

    Units: k_pf in 1/s; window in units of r (s of reference).
    """

    name: ClassVar[str] = "pf"
    k_sigma: float = 0.0
    a_rt: float = 0.0
    k_pf: float = 20.0
    window: float = 1.0
    metric: str = "lyapunov"
    curvature_min: float = 1e-6
    jump_tol: float = 1e-4
    uses_loop: ClassVar[bool] = True
    failure_status: ClassVar[str] = "projection_undefined"
    h_r: ClassVar[float] = 1e-5
    """Step of the central differences in r (for ``lyapunov``), units of r."""
    h_t: ClassVar[float] = 1e-6
    """Step along q' of the central differences in q (for ``lyapunov``), s."""

    def distance(self, loop: Any, q: Any, r: Any, t: Any, xp: Any) -> tuple[Any, Any, Any, Any]:
        """D, G = dD/dr, dG/dr and, for ``distance``, dG/dq as a function of q' (else None)."""
        ref = loop.path.flat(r, max(loop.plant.path_order, 2), xp)
        if self.metric == "distance":
            pos = [loop.plant.state_names.index(n) for n in loop.plant.position_names]
            e = [q[i] - ref[k][0] for k, i in enumerate(pos)]
            D = sum(0.5 * ek * ek for ek in e)
            G = -sum(ek * ref[k][1] for k, ek in enumerate(e))
            dGdr = sum(ref[k][1] * ref[k][1] - ek * ref[k][2] for k, ek in enumerate(e))
            return D, G, dGdr, pos
        out = loop.controller.evaluate(q, r, t, ref, xp)
        return out.V, out.g, None, None

    def sigma_loop(self, loop: Any, q: Any, r: Any, t: Any, ref: Any, out: Any, dq: Any, xp: Any) -> Any:
        if self.metric == "distance":
            D, G, dGdr, pos = self.distance(loop, q, r, t, xp)
            dGdq_qdot = -sum(dq[i] * ref[k][1] for k, i in enumerate(pos))
        else:
            D, G = out.V, out.g
            h, e = self.h_r, self.h_t
            g_plus = self.distance(loop, q, r + h, t, xp)[1]
            g_minus = self.distance(loop, q, r - h, t, xp)[1]
            dGdr = (g_plus - g_minus) / (2.0 * h)
            q_plus = tuple(qi + e * di for qi, di in zip(q, dq))
            q_minus = tuple(qi - e * di for qi, di in zip(q, dq))
            dGdq_qdot = (loop.controller.evaluate(q_plus, r, t, ref, xp).g
                         - loop.controller.evaluate(q_minus, r, t, ref, xp).g) / (2.0 * e)
        flat_floor = self.curvature_min * (D + 1e-12) / (self.window * self.window)
        if xp.is_array:
            ok = dGdr > flat_floor
            return xp.where(ok, -(dGdq_qdot + self.k_pf * G) / xp.where(ok, dGdr, 1.0), float("nan"))
        if not dGdr > flat_floor:
            raise ProjectionUndefined(
                f"projection undefined at r = {r:.6g}: d2D/dr2 = {dGdr:.3g} is not above {flat_floor:.3g} "
                f"(no strict minimum of the {self.metric} measure along the path)")
        return -(dGdq_qdot + self.k_pf * G) / dGdr

    def sigma(self, out: ControlOutput, r: Any, t: Any, ref: Any, xp: Any) -> Any:
        raise TypeError("PF needs the loop: ClosedLoop calls sigma_loop")

    def _scan(self, loop: Any, q: Any, r: float, t: float, n: int = 201) -> tuple[Any, Any]:
        import numpy as np

        from eatrun.util.xp import ARRAY

        grid = r + np.linspace(-self.window, self.window, n)
        qa = tuple(np.full(n, float(v)) for v in q)
        return grid, np.asarray(self.distance(loop, qa, grid, np.full(n, t), ARRAY)[0], dtype=float)

    def initial_r(self, loop: Any, q: Any, r0: float, t0: float) -> float:
        """The local minimiser of D(q, r) reached from r0: scan +-window around r0, move the
        window while the smallest value is at its edge (at most 20 windows), then refine
        between the grid neighbours by golden section."""
        center = r0
        for _ in range(20):
            grid, D = self._scan(loop, q, center, t0)
            k = int(D.argmin())
            if 0 < k < len(grid) - 1:
                break
            center = float(grid[k])
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
        from eatrun.util.xp import SCALAR

        invphi = (math.sqrt(5.0) - 1.0) / 2.0
        a, b = float(lo), float(hi)
        for _ in range(80):
            c, d = b - invphi * (b - a), a + invphi * (b - a)
            if self.distance(loop, q, c, t0, SCALAR)[0] < self.distance(loop, q, d, t0, SCALAR)[0]:
                b = d
            else:
                a = c
        return 0.5 * (a + b)

    def check(self, loop: Any, t: float, y: Any) -> str | None:
        """Why the projection is undefined at (t, y), or None.

        Scans D(q, r') on a grid over r' in [r - window, r + window]. The current basin is the
        stretch around r over which D rises monotonically away from r; a grid point outside it
        with D <= D(q, r) + jump_tol (D(q, r) + range of D over the window) means the minimiser
        is not unique or is about to jump (the range term makes the test independent of the
        grid's resolution when the robot is on the path, D(q, r) = 0).
        """
        n = loop.n_states
        q, r = tuple(float(v) for v in y[:n]), float(y[-1])
        grid, D = self._scan(loop, q, r, t)
        c = len(grid) // 2  # grid[c] == r
        lb, rb = c, c
        while lb > 0 and D[lb - 1] >= D[lb]:
            lb -= 1
        while rb < len(D) - 1 and D[rb + 1] >= D[rb]:
            rb += 1
        outside = [i for i in range(len(D)) if i < lb or i > rb]
        if not outside:
            return None
        k = min(outside, key=lambda i: D[i])
        if D[k] <= D[c] + self.jump_tol * (abs(D[c]) + float(D.max() - D.min()) + 1e-12):
            return (f"projection undefined at t = {t:.6g} s: the {self.metric} measure at r = {grid[k]:.6g} "
                    f"({D[k]:.6g}) is no larger than at the current r = {r:.6g} ({D[c]:.6g}), in another basin: "
                    "the minimiser is not unique or jumps")
        return None


METHODS.register("pf", PF, "path following by projection (Remark 3 baseline): r minimises V or the distance")

METHOD_LABELS: dict[str, str] = {"tt": "TT", "ndeat": "NDEAT", "sdeat": "SDEAT", "pf": "PF"}
"""How every table, figure legend and report writes a method (the paper's names)."""


def method_label(name: str) -> str:
    """The display name of tracking method ``name`` (TT, NDEAT, SDEAT, PF; other names as given)."""
    return METHOD_LABELS.get(name, name)
