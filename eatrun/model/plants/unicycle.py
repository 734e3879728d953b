"""The unicycle robot of the paper's Section 2 and its Lyapunov-based tracking controller.

Plant (kinematic unicycle), state q = (x, y, theta) in m, m, rad; inputs u1 (forward speed,
m/s) and u2 (turn rate, rad/s); the actuator signals are the inputs themselves:
    x' = a1 cos(theta),   y' = a1 sin(theta),   theta' = a2.
Input limits are the generic saturation wrapper (``perturbations.saturation.limits`` with
signals ``u1``, ``u2``); the defaults leave saturation off, because Lemma 1 and the identity
below hold only for the unclipped inputs.

Reference from a planar path (x_des(r), y_des(r)) with r-derivatives x', x'', y', y'':
    theta_des = atan2(y', x'),   u1d = sqrt(x'^2 + y'^2),   u2d = (x' y'' - y' x'') / (x'^2 + y'^2),
so the path must be regular (u1d != 0, as Lemma 1 requires u_des != 0) and path_order is 2.

Controller (Springer Handbook of Robotics, 34.4.2, Morin & Samson), errors in the reference
frame, with e_x = x - x_des, e_y = y - y_des and phi = theta - theta_des:
    z1 =  cos(theta_des) e_x + sin(theta_des) e_y
    z2 = -sin(theta_des) e_x + cos(theta_des) e_y
    z3 =  tan(phi)                                           (defined for |phi| != pi/2)
    V  = (z1^2 + z2^2 + z3^2 / k2) / 2
    w1 = -k1 |u1d| (z1 + z2 z3),   w2 = -k2 u1d z2 - k3 |u1d| z3
    u1 = (u1d + w1) / cos(phi),    u2 = u2d + w2 cos^2(phi).
Under TT the error dynamics are z1' = u2d z2 + w1, z2' = -u2d z1 + (u1d + w1) z3, z3' = w2, so
    dV/dt = -k1 |u1d| (z1 + z2 z3)^2 - (k3 / k2) |u1d| z3^2  <= 0.

Rate-law term (Lemma 1). With f_des = (u1d cos theta_des, u1d sin theta_des, u2d),
    dh_e/dq_des f_des = (-u1d + z2 u2d,  -z1 u2d,  -u2d (1 + z3^2))
(the paper prints +z1 u2d in the second component, a misprint: NOTES section 3), and
dV/de = (z1, z2, z3 / k2), so the z1 z2 u2d terms cancel and
    g = -z1 u1d - z3 u2d (1 + z3^2) / k2.
The general NDEAT e_sigma = -k_sigma g = k_sigma (z1 u1d + z3 u2d (1 + z3^2) / k2) is the
paper's printed e_sigma. Units: V in m^2 (k2 in 1/m^2), g in m^2/s, so k_sigma is in s/m^2 and
a_rt (V2 = V + a_rt (r - t)^2 / 2) in m^2/s^2.

Singularity. z3 and u1 are undefined at |phi| = pi/2. Unsaturated, V is non-increasing under
TT and NDEAT (dV/dt = dV/dt|_TT - k_sigma g^2), so |z3| <= sqrt(2 k2 V(0)). Under SDEAT V itself
can rise (it does on ``unicycle_figure8.yaml`` between t = 4.59 and 5.2 s, while r - t shrinks);
only V2 = V + a_rt (r - t)^2 / 2 is non-increasing (dV2/dt = dV/dt|_TT - k_sigma (g + a_rt (r - t))^2),
so V <= V2(t) <= V2(0) = V(0) + a_rt r0^2 / 2 and |z3| <= sqrt(2 k2 V2(0)). Either way a run
that starts away from the singularity never reaches it; a run that starts there (or gets there
under saturation) ends with status ``diverged``: where
|cos(phi)| < ``cos_min`` the scalar evaluation raises :class:`SingularControlError`, which the
simulator reports as a right-hand-side failure with the message. (``singular_reason(q)`` alone
cannot see it: the singularity depends on theta_des(r), not on the state q only.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from pydantic import Field

from eatrun.model.base import ControlOutput, PlantSpec
from eatrun.util.strict import Strict
from eatrun.util.xp import fabs, sincos, sqrt, where


class SingularControlError(ArithmeticError):
    """The unicycle controller is undefined at this (q, r): |cos(theta - theta_des)| too small,
    or the reference speed u1d is 0. An ``ArithmeticError`` so the simulator ends the run
    ``diverged`` with this message instead of crashing."""


class UnicycleConfig(Strict):
    type: Literal["unicycle"] = "unicycle"


class MorinSamsonConfig(Strict):
    type: Literal["morin_samson"] = "morin_samson"
    k1: float = Field(1.0, gt=0, description="k1, 1/m: w1 = -k1 |u1d| (z1 + z2 z3) (along-track gain)")
    k2: float = Field(1.0, gt=0, description="k2, 1/m^2: weight 1/k2 of z3^2 in V and gain on z2 in w2")
    k3: float = Field(2.0, gt=0, description="k3, 1/m: w2 = -k2 u1d z2 - k3 |u1d| z3 (heading damping)")
    cos_min: float = Field(
        1e-3, gt=0, lt=1,
        description="|cos(theta - theta_des)| below this: z3 = tan(theta - theta_des) is singular, run ends")


# ----------------------------------------------------------------------------------- kernel functions
# Written once (convention: eatrun.model.paths.analytic); X, Y are the path's derivatives at r.


def unicycle_actuators(q: Any, u: Any) -> tuple[Any, Any]:
    return (u[0], u[1])


def unicycle_rhs(p: Any, o: int, q: Any, a: Any) -> tuple[Any, Any, Any]:
    """(x', y', theta') for the applied (u1 m/s, u2 rad/s); no parameters."""
    s, c = sincos(q[2])
    return (a[0] * c, a[0] * s, a[1])


def morin_samson_control(p: Any, o: int, q: Any, X: Any, Y: Any, r: Any, t: Any) -> tuple[Any, Any, Any, Any]:
    """The module docstring's law: ((u1, u2), V, g, singular); p[o:o + 4] = (k1, k2, k3, cos_min).

    ``singular`` where the reference stops (u1d = 0: theta_des undefined; the outputs are NaN)
    or |cos(theta - theta_des)| < cos_min (z3 = tan(theta - theta_des) undefined)."""
    k1, k2, k3, cos_min = p[o], p[o + 1], p[o + 2], p[o + 3]
    xd1, yd1 = X[1], Y[1]
    v2 = xd1 * xd1 + yd1 * yd1
    stopped = v2 <= 0.0
    v2 = where(stopped, math.nan, v2)
    u1d = sqrt(v2)
    u2d = (xd1 * Y[2] - yd1 * X[2]) / v2
    c, s = xd1 / u1d, yd1 / u1d  # cos, sin of theta_des = atan2(y', x')
    ex, ey = q[0] - X[0], q[1] - Y[0]
    z1 = c * ex + s * ey
    z2 = -s * ex + c * ey
    st, ct = sincos(q[2])  # phi = theta - theta_des through its cosine and sine (no wrapping)
    cp = ct * c + st * s
    sp = st * c - ct * s
    singular = (fabs(cp) < cos_min) | stopped
    z3 = sp / cp
    au1d = fabs(u1d)
    w1 = -k1 * au1d * (z1 + z2 * z3)
    w2 = -k2 * u1d * z2 - k3 * au1d * z3
    u1 = (u1d + w1) / cp
    u2 = u2d + w2 * cp * cp
    V = 0.5 * (z1 * z1 + z2 * z2 + z3 * z3 / k2)
    g = -z1 * u1d - z3 * u2d * (1.0 + z3 * z3) / k2
    return (u1, u2), V, g, singular


@dataclass(frozen=True)
class UnicyclePlant:
    """x' = a1 cos(theta), y' = a1 sin(theta), theta' = a2; a = applied (u1 m/s, u2 rad/s)."""

    name: ClassVar[str] = "unicycle"
    Config: ClassVar[type] = UnicycleConfig
    config: UnicycleConfig
    state_names: tuple[str, ...] = ("x", "y", "theta")
    input_names: tuple[str, ...] = ("u1", "u2")
    actuator_names: tuple[str, ...] = ("u1", "u2")
    position_names: tuple[str, ...] = ("x", "y")
    path_order: int = 2
    kernel: ClassVar[Any] = staticmethod(unicycle_rhs)
    actuator_kernel: ClassVar[Any] = staticmethod(unicycle_actuators)
    params: tuple[float, ...] = ()

    @property
    def windup(self) -> dict[str, str]:
        """No actuator signal is integrated by an input: nothing to anti-wind-up."""
        return {}

    def actuators(self, q: tuple[Any, ...], u: tuple[Any, ...]) -> tuple[Any, ...]:
        """The actuator signals are the demanded inputs (u1, u2)."""
        return unicycle_actuators(q, u)

    def rhs(self, q: tuple[Any, ...], a: tuple[Any, ...], xp: Any) -> tuple[Any, ...]:
        """(x', y', theta') in m/s, m/s, rad/s for the applied signals a = (u1, u2)."""
        return unicycle_rhs(self.params, 0, q, a)

    def initial_state(self, ref: Any, error: dict[str, float], mode: str) -> tuple[float, ...]:
        """(x_des + e_x, y_des + e_y, theta_des + e_theta) at r0.

        The kinematic unicycle has no velocity state, so ``hover`` (at rest) and ``reference``
        coincide: both put the robot on the reference pose offset by the initial errors.

        Parameters
        ----------
        ref : the path's flat output (X, Y) at r0, to order >= 1.
        error : initial errors ``x``, ``y`` (m) and ``theta`` (rad); missing keys are 0.
        mode : ``reference`` or ``hover`` (the same here).
        """
        X, Y = ref
        # atan2(0, 0) = 0: on a path with zero speed at r0 the heading is undefined and the
        # first evaluation of the controller ends the run (SingularControlError).
        th_des = math.atan2(float(Y[1]), float(X[1]))
        return (float(X[0]) + error.get("x", 0.0), float(Y[0]) + error.get("y", 0.0),
                th_des + error.get("theta", 0.0))


@dataclass(frozen=True)
class MorinSamsonController:
    """The Lyapunov-based TT law of Handbook 34.4.2 (module docstring), evaluated at r."""

    name: ClassVar[str] = "morin_samson"
    Config: ClassVar[type] = MorinSamsonConfig
    config: MorinSamsonConfig
    plant: UnicycleConfig
    e_rt_gain: float | None = None
    """Unused (the Section 1 SDEAT form exists only for the integrator)."""
    kernel: ClassVar[Any] = staticmethod(morin_samson_control)

    @property
    def params(self) -> tuple[float, ...]:
        c = self.config
        return (c.k1, c.k2, c.k3, c.cos_min)

    def evaluate(self, q: tuple[Any, ...], r: Any, t: Any, ref: Any, xp: Any) -> ControlOutput:
        """u = (u1 m/s, u2 rad/s), V (m^2), g (m^2/s) and the singular flag at (q, r).

        Parameters
        ----------
        q : state (x m, y m, theta rad).
        r : path parameter (unit r = s on the reference).
        t : time, s (unused: the law is time-invariant given r).
        ref : the path's flat output at r, to order 2.
        xp : array namespace (:mod:`eatrun.util.xp`).

        Raises
        ------
        SingularControlError
            In scalar mode where |cos(theta - theta_des)| < ``cos_min`` or u1d = 0.
        """
        X, Y = ref
        u, V, g, singular = morin_samson_control(self.params, 0, q, X, Y, r, t)
        if not xp.is_array and singular:
            if not X[1] * X[1] + Y[1] * Y[1] > 0.0:
                raise SingularControlError(f"reference speed u1d = 0 at r = {r:.6g}: theta_des and u2d undefined "
                                           "(the path must be regular)")
            th_des = math.atan2(Y[1], X[1])
            raise SingularControlError(self._singular_message(q, th_des, math.cos(q[2] - th_des)))
        return ControlOutput(u=u, V=V, g=g, singular=singular)

    def _singular_message(self, q: tuple[Any, ...], th_des: float, cp: float) -> str:
        phi = math.atan2(math.sin(q[2] - th_des), math.cos(q[2] - th_des))
        return (f"unicycle controller singular: theta - theta_des = {phi:.6g} rad "
                f"(|cos(theta - theta_des)| = {abs(cp):.3g} < cos_min = {self.config.cos_min:g}; "
                f"z3 = tan(theta - theta_des) and u1 = (u1d + w1) / cos(theta - theta_des) are undefined "
                f"at |theta - theta_des| = pi/2)")

    def singular_reason(self, q: tuple[float, ...], ref: Any = None) -> str | None:
        """Why u is undefined at state q, or None.

        The singularity |theta - theta_des(r)| = pi/2 depends on r: with ``ref`` (the path's flat
        output at r) it is checked; with the state alone there is nothing to say (None), and the
        guard in :meth:`evaluate` ends the run instead.
        """
        if ref is None:
            return None
        X, Y = ref
        if X[1] == 0.0 and Y[1] == 0.0:
            return "reference speed u1d = 0: theta_des undefined (the path must be regular)"
        th_des = math.atan2(Y[1], X[1])
        cp = math.cos(q[2] - th_des)
        if abs(cp) < self.config.cos_min:
            return self._singular_message(q, th_des, cp)
        return None


DEFAULTS: dict[str, Any] = {
    "controller": {"type": "morin_samson"},
    "path": {"type": "circle", "center": [0.0, 0.0], "radius": 2.0, "speed": 1.0, "start_angle": -1.5707963267948966},
    "tracking": {"k_sigma": 0.5, "a_rt": 1.0},
    "initial": {"error": {"x": -1.5, "y": 0.0, "theta": 1.0}},
    "perturbations": {"saturation": {"enabled": False, "limits": {}}},
    "simulation": {"duration": 20.0},
}
"""Unicycle defaults (the paper gives no numbers for its Section 2 example).

Controller gains k1 = 1 1/m, k2 = 1 1/m^2, k3 = 2 1/m (MorinSamsonConfig): on a straight path at
speed v the linearised errors have poles -k1 v (z1) and the roots of s^2 + k3 v s + k2 v^2 (z2, z3),
so k3^2 = 4 k2 makes the lateral loop critically damped, all poles at -1 1/s for v = 1 m/s.
k_sigma = 0.5 s/m^2: a 1 m along-track lag at 1 m/s lowers sigma by 0.5, the same scale as the
Section 1 K_r = 0.5 (sigma = 1 + k_sigma e u_des there). a_rt = 1 m^2/s^2: a 1 s lag at 1 m/s
weighs in V2 like 1 m of position error, and near e = 0 r - t decays at k_sigma a_rt = 0.5 1/s,
close to the paper's PVTOL value K_sigma A_rt = 0.4 1/s. Saturation off: Lemma 1 assumes
unclipped inputs (enable it with perturbations.saturation.limits: {u1: [lo, hi], u2: [lo, hi]}).
Path: a circle of radius 2 m at 1 m/s starting at (0, -2) heading +x. Initial errors e_x = -1.5 m
(the robot 1.5 m behind) and e_theta = 1 rad; 20 s.
"""

SPEC = PlantSpec(UnicyclePlant, {"morin_samson": MorinSamsonController}, DEFAULTS,
                 initial_error_keys=("x", "y", "theta"))
"""The registry entry (``PLANTS``, ``plant.type: unicycle``)."""
