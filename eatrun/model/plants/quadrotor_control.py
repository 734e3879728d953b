"""Controllers of the quadrotor (:mod:`eatrun.model.plants.quadrotor`) as kernel functions.

Signature (the 3D extension of the planar ``fn(p, o, q, X, Y, r, t)``)::

    fn(p, o, q, X, Y, Z, PSI, r, t) -> ((u1, u2, u3, u4), V, g, singular)

X, Y, Z are the reference position's derivatives 0..4 with respect to r at r (X[k] = d^k x_d / dr^k;
the controller reads X[1] as the desired velocity, as the planar controllers do), PSI the yaw
reference's derivatives 0..2 (rad, rad/s, rad/s^2), u the commanded rotor speeds (rad/s), V the
controller's Lyapunov function and g = dV/dr at the fixed state q, analytic.

``open_loop``: rotor speed commands replayed from a table (t, w1, w2, w3, w4), linear interpolation
in t, the end rows held outside the table; V = g = 0 (no Lyapunov function: every rate law then
gives r' = 1, i.e. TT).

``se3``: Lee, Leok & McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)", CDC 2010
(extended: arXiv:1003.2005), with RotorPy's mass- and inertia-normalised gains (RotorPy's
``rotorpy/controllers/quadrotor_control.py``, ``SE3Control``: kp_pos = (6.5, 6.5, 15),
kd_pos = (4, 4, 9), kp_att = 544, kd_att = 46.64, used for every vehicle). With e_3 = (0, 0, 1), z up::

    e_x = x - x_d,  e_v = v - v_d
    A   = -kp_pos e_x - kd_pos e_v + a_d + g e_3      (F_des / m, per axis products)
    f   = m A . R e_3
    b_3c = A / |A|,  b_2c = b_3c x b_1d / |b_3c x b_1d|,  b_1c = b_2c x b_3c,  b_1d = (cos psi, sin psi, 0)
    R_c = [b_1c b_2c b_3c],  Omega_c = (R_c^T R_c')^v,  Omega_c' = d/dt Omega_c
    e_R = 1/2 (R_c^T R - R^T R_c)^v,  e_Omega = Omega - R^T R_c Omega_c
    M   = J (-kp_att e_R - kd_att e_Omega - Omega^ R^T R_c Omega_c + R^T R_c Omega_c') + Omega x J Omega

R_c' and R_c'' need A' and A'': along the controller's model (thrust f as commanded, no motor lag,
no drag) v' = (f/m) b_3 - g e_3 and b_3' = R (Omega x e_3), so

    e_a  = (A . b_3) b_3 - g e_3 - a_d                    A'  = -kp_pos e_v - kd_pos e_a + j_d
    (f/m)' = A' . b_3 + A . b_3'                          e_j = (f/m)' b_3 + (f/m) b_3' - j_d
    A'' = -kp_pos e_a - kd_pos e_j + s_d

(j_d = X[3], s_d = X[4]: the reference's jerk and snap). The unit-vector and cross-product
derivatives are carried as second-order jets (:func:`frame_jet`). RotorPy's ``SE3Control``
simplifies this: it takes Omega_c = (0, 0, psi') in the body frame (e_Omega = Omega - (0, 0, psi'))
and drops the feed-forward terms -Omega^ R^T R_c Omega_c + R^T R_c Omega_c'; the two agree at
hover and differ along accelerating references (the full form tracks jerk and snap).

V is the Lyapunov function of the paper's proof, V = V_1 + V_2 with the position part V_1 =
1/2 k_x |e_x|^2 + 1/2 m |e_v|^2 + c_1 e_x . e_v and the attitude part V_2 = 1/2 e_Omega . J e_Omega +
k_R Psi + c_2 e_R . e_Omega, Psi = 1/2 tr(I - R_c^T R). RotorPy's gains are Lee's divided by m
(position) and by J (attitude): the closed-loop error dynamics are Lee's with m = 1, J = I,
k_x = kp_pos, k_v = kd_pos, k_R = kp_att, k_Omega = kd_att, so::

    V = sum_i (1/2 kp_pos_i e_x,i^2 + 1/2 e_v,i^2 + c_1 e_x,i e_v,i)
        + 1/2 |e_Omega|^2 + kp_att Psi + c_2 e_R . e_Omega

V is positive definite for c_1^2 < min kp_pos and c_2^2 < kp_att, and V' < 0 for the decoupled
error dynamics when also c_1 < 4 kp kd / (kd^2 + 4 kp) on every axis and c_2 < 4 kp_att kd_att /
(kd_att^2 + 4 kp_att) (Lee's bounds on c_1, c_2 in the limit of small attitude errors, alpha -> 0);
the defaults are half these bounds. g = dV/dr at fixed state: the same jets with the second
direction d/dr (dA/dr = kp_pos x_d' + kd_pos v_d' + a_d', dA'/dr = kp_pos a_d - kd_pos de_a/dr + s_d,
de_a/dr = (dA/dr . b_3) b_3 - j_d), so g needs X[1..4] and PSI[0..2] and no finite difference.

Singular (the run ends there): |A| < accel_min (a demanded free fall: no thrust direction) or
|b_3c x b_1d| < heading_min (the thrust axis along the heading: yaw undefined); u = 0 there.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, PrivateAttr, ValidationInfo, field_validator, model_validator

from eatrun.model.base import ControlOutput, PlantSpec
from eatrun.model.plants.quadrotor import DEFAULTS as QUADROTOR_DEFAULTS
from eatrun.model.plants.quadrotor import (  # noqa: F401 (flat_to_state, rot_to_quat: re-exported)
    QuadrotorConfig,
    QuadrotorPlant,
    cross3,
    dot3,
    flat_to_state,
    frame_jet,
    inertia_matrix,
    mix,
    mixer_params,
    quat_to_rot,
    rot_to_quat,
)
from eatrun.model.plants.quadrotor_flat import FlatDynamicController
from eatrun.util.inputs import read_parsed
from eatrun.util.strict import Strict
from eatrun.util.xp import clip, segment, sincos, where


def se3_c_bounds(kp_pos: tuple[float, ...], kd_pos: tuple[float, ...], kp_att: float,
                 kd_att: float) -> tuple[float, float]:
    """The upper bounds of c_1 and c_2 (see the module docstring)."""
    c1 = min(min(math.sqrt(kp), 4.0 * kp * kd / (kd * kd + 4.0 * kp)) for kp, kd in zip(kp_pos, kd_pos))
    c2 = min(math.sqrt(kp_att), 4.0 * kp_att * kd_att / (kd_att * kd_att + 4.0 * kp_att))
    return c1, c2


class SE3Config(Strict):
    """Gains of the geometric controller, RotorPy's names and Crazyflie defaults."""

    type: Literal["se3"] = "se3"
    kp_pos: tuple[float, float, float] = Field((6.5, 6.5, 15.0), description="position gain per world axis, 1/s^2")
    kd_pos: tuple[float, float, float] = Field((4.0, 4.0, 9.0), description="velocity gain per world axis, 1/s")
    kp_att: float = Field(544.0, gt=0, description="attitude gain, 1/s^2")
    kd_att: float = Field(46.64, gt=0, description="body-rate gain, 1/s")
    c1: float | None = Field(None, gt=0, description="cross term of V_1, 1/s; default: half its bound")
    c2: float | None = Field(None, gt=0, description="cross term of V_2, 1/s; default: half its bound")
    accel_min: float = Field(1e-3, gt=0, description="|A| below this (m/s^2) is singular")
    heading_min: float = Field(1e-3, gt=0, description="|b_3c x b_1d| below this is singular")
    form: Literal["full", "rotorpy"] = Field(
        "full", description="full: Lee's desired body rate and its derivative; rotorpy: RotorPy's simplification")

    @model_validator(mode="after")
    def _check(self) -> SE3Config:
        if min(self.kp_pos) <= 0 or min(self.kd_pos) <= 0:
            raise ValueError(f"kp_pos {list(self.kp_pos)} and kd_pos {list(self.kd_pos)} must be positive")
        b1, b2 = se3_c_bounds(self.kp_pos, self.kd_pos, self.kp_att, self.kd_att)
        for name, c, b in (("c1", self.c1, b1), ("c2", self.c2, b2)):
            if c is not None and c >= b:
                raise ValueError(f"{name} = {c:g} must be below {b:.6g} for V to be a Lyapunov function of these gains")
        return self

    def cross_terms(self) -> tuple[float, float]:
        """(c_1, c_2) as used."""
        b1, b2 = se3_c_bounds(self.kp_pos, self.kd_pos, self.kp_att, self.kd_att)
        return (0.5 * b1 if self.c1 is None else self.c1, 0.5 * b2 if self.c2 is None else self.c2)


# ----------------------------------------------------------------------------------- the controller


def se3_control(p: Any, o: int, q: Any, X: Any, Y: Any, Z: Any, PSI: Any, r: Any, t: Any) -> tuple[Any, Any, Any, Any]:
    """Lee et al.'s geometric controller: ((w1, w2, w3, w4) commanded, V, g, singular).

    p[o:o + 41] = m, g, J (9, row-major), kp_pos (3), kd_pos (3), kp_att, kd_att, c1, c2,
    accel_min, heading_min, form (1: full, 0: rotorpy), then the mixer's 17 (:func:`eatrun.model.plants.quadrotor.mix`).
    Equations in the module docstring."""
    m, grav = p[o], p[o + 1]
    J00, J01, J02, J10, J11, J12, J20, J21, J22 = (p[o + 2], p[o + 3], p[o + 4], p[o + 5], p[o + 6],
                                                  p[o + 7], p[o + 8], p[o + 9], p[o + 10])
    kpx, kpy, kpz, kdx, kdy, kdz = p[o + 11], p[o + 12], p[o + 13], p[o + 14], p[o + 15], p[o + 16]
    kR, kO, c1, c2 = p[o + 17], p[o + 18], p[o + 19], p[o + 20]
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = quat_to_rot(q[6], q[7], q[8], q[9])
    Rx, Ry, Rz = (R00, R10, R20), (R01, R11, R21), (R02, R12, R22)  # body axes in the world frame
    Om = (q[10], q[11], q[12])
    ex = (q[0] - X[0], q[1] - Y[0], q[2] - Z[0])
    ev = (q[3] - X[1], q[4] - Y[1], q[5] - Z[1])
    vd, ad, jd, sd = (X[1], Y[1], Z[1]), (X[2], Y[2], Z[2]), (X[3], Y[3], Z[3]), (X[4], Y[4], Z[4])
    A = (-kpx * ex[0] - kdx * ev[0] + ad[0], -kpy * ex[1] - kdy * ev[1] + ad[1], -kpz * ex[2] - kdz * ev[2] + ad[2] + grav)
    fm = dot3(A, Rz)
    ea = (fm * Rz[0] - ad[0], fm * Rz[1] - ad[1], fm * Rz[2] - grav - ad[2])
    b3d = (R00 * Om[1] - R01 * Om[0], R10 * Om[1] - R11 * Om[0], R20 * Om[1] - R21 * Om[0])  # R (Omega x e3)
    At = (-kpx * ev[0] - kdx * ea[0] + jd[0], -kpy * ev[1] - kdy * ea[1] + jd[1], -kpz * ev[2] - kdz * ea[2] + jd[2])
    fmt = dot3(At, Rz) + dot3(A, b3d)
    ej = (fmt * Rz[0] + fm * b3d[0] - jd[0], fmt * Rz[1] + fm * b3d[1] - jd[1], fmt * Rz[2] + fm * b3d[2] - jd[2])
    Att = (-kpx * ea[0] - kdx * ej[0] + sd[0], -kpy * ea[1] - kdy * ej[1] + sd[1], -kpz * ea[2] - kdz * ej[2] + sd[2])
    sp, cp = sincos(PSI[0])
    c = (cp, sp, 0.0 * sp)
    ct = (-PSI[1] * sp, PSI[1] * cp, 0.0 * sp)
    w2 = PSI[1] * PSI[1]
    ctt = (-PSI[2] * sp - w2 * cp, PSI[2] * cp - w2 * sp, 0.0 * sp)
    # d/dt twice (the control) ...
    b1, b1t, _, b1tt, b2, b2t, _, b2tt, b3, b3t, _, b3tt, nA, nC = frame_jet(A, At, At, Att, c, ct, ct, ctt)
    Oc = (dot3(b3, b2t), dot3(b1, b3t), dot3(b2, b1t))
    Ocd = (dot3(b3t, b2t) + dot3(b3, b2tt), dot3(b1t, b3t) + dot3(b1, b3tt), dot3(b2t, b1t) + dot3(b2, b1tt))
    E00, E01, E02 = dot3(b1, Rx), dot3(b1, Ry), dot3(b1, Rz)  # E = R_c^T R
    E10, E11, E12 = dot3(b2, Rx), dot3(b2, Ry), dot3(b2, Rz)
    E20, E21, E22 = dot3(b3, Rx), dot3(b3, Ry), dot3(b3, Rz)
    eR = (0.5 * (E21 - E12), 0.5 * (E02 - E20), 0.5 * (E10 - E01))
    OcB = (E00 * Oc[0] + E10 * Oc[1] + E20 * Oc[2], E01 * Oc[0] + E11 * Oc[1] + E21 * Oc[2],
           E02 * Oc[0] + E12 * Oc[1] + E22 * Oc[2])  # R^T R_c Omega_c
    OcdB = (E00 * Ocd[0] + E10 * Ocd[1] + E20 * Ocd[2], E01 * Ocd[0] + E11 * Ocd[1] + E21 * Ocd[2],
            E02 * Ocd[0] + E12 * Ocd[1] + E22 * Ocd[2])
    full = p[o + 23] > 0.5
    eO = (where(full, Om[0] - OcB[0], Om[0]), where(full, Om[1] - OcB[1], Om[1]),
          where(full, Om[2] - OcB[2], Om[2] - PSI[1]))
    hw = cross3(Om, OcB)
    ff = (where(full, OcdB[0] - hw[0], 0.0), where(full, OcdB[1] - hw[1], 0.0), where(full, OcdB[2] - hw[2], 0.0))
    al = (-kR * eR[0] - kO * eO[0] + ff[0], -kR * eR[1] - kO * eO[1] + ff[1], -kR * eR[2] - kO * eO[2] + ff[2])
    L = (J00 * Om[0] + J01 * Om[1] + J02 * Om[2], J10 * Om[0] + J11 * Om[1] + J12 * Om[2],
         J20 * Om[0] + J21 * Om[1] + J22 * Om[2])
    gyro = cross3(Om, L)
    Mx = J00 * al[0] + J01 * al[1] + J02 * al[2] + gyro[0]
    My = J10 * al[0] + J11 * al[1] + J12 * al[2] + gyro[1]
    Mz = J20 * al[0] + J21 * al[1] + J22 * al[2] + gyro[2]
    singular = (nA < p[o + 21]) | (nC < p[o + 22])
    w = mix(p, o + 24, m * fm, Mx, My, Mz)
    u = (where(singular, 0.0, w[0]), where(singular, 0.0, w[1]), where(singular, 0.0, w[2]), where(singular, 0.0, w[3]))
    Psi = 0.5 * (3.0 - E00 - E11 - E22)
    V = (0.5 * (kpx * ex[0] * ex[0] + kpy * ex[1] * ex[1] + kpz * ex[2] * ex[2]) + 0.5 * dot3(ev, ev) + c1 * dot3(ex, ev)
         + 0.5 * dot3(eO, eO) + kR * Psi + c2 * dot3(eR, eO))
    # ... and d/dt, d/dr (g = dV/dr at fixed q)
    dA = (kpx * vd[0] + kdx * ad[0] + jd[0], kpy * vd[1] + kdy * ad[1] + jd[1], kpz * vd[2] + kdz * ad[2] + jd[2])
    dAb = dot3(dA, Rz)
    dea = (dAb * Rz[0] - jd[0], dAb * Rz[1] - jd[1], dAb * Rz[2] - jd[2])
    dAt = (kpx * ad[0] - kdx * dea[0] + sd[0], kpy * ad[1] - kdy * dea[1] + sd[1], kpz * ad[2] - kdz * dea[2] + sd[2])
    _, _, b1r, b1tr, _, _, b2r, b2tr, _, _, b3r, b3tr, _, _ = frame_jet(A, At, dA, dAt, c, ct, ct, ctt)
    dOc = (dot3(b3r, b2t) + dot3(b3, b2tr), dot3(b1r, b3t) + dot3(b1, b3tr), dot3(b2r, b1t) + dot3(b2, b1tr))
    F00, F01, F02 = dot3(b1r, Rx), dot3(b1r, Ry), dot3(b1r, Rz)  # dE/dr
    F10, F11, F12 = dot3(b2r, Rx), dot3(b2r, Ry), dot3(b2r, Rz)
    F20, F21, F22 = dot3(b3r, Rx), dot3(b3r, Ry), dot3(b3r, Rz)
    deR = (0.5 * (F21 - F12), 0.5 * (F02 - F20), 0.5 * (F10 - F01))
    deO = (-(F00 * Oc[0] + F10 * Oc[1] + F20 * Oc[2] + E00 * dOc[0] + E10 * dOc[1] + E20 * dOc[2]),
           -(F01 * Oc[0] + F11 * Oc[1] + F21 * Oc[2] + E01 * dOc[0] + E11 * dOc[1] + E21 * dOc[2]),
           -(F02 * Oc[0] + F12 * Oc[1] + F22 * Oc[2] + E02 * dOc[0] + E12 * dOc[1] + E22 * dOc[2]))
    deO = (where(full, deO[0], 0.0), where(full, deO[1], 0.0), where(full, deO[2], -PSI[2]))
    g = (-(kpx * ex[0] + c1 * ev[0]) * vd[0] - (kpy * ex[1] + c1 * ev[1]) * vd[1] - (kpz * ex[2] + c1 * ev[2]) * vd[2]
         - dot3((ev[0] + c1 * ex[0], ev[1] + c1 * ex[1], ev[2] + c1 * ex[2]), ad)
         + dot3(eO, deO) - 0.5 * kR * (F00 + F11 + F22) + c2 * (dot3(deR, eO) + dot3(eR, deO)))
    return u, V, g, singular


def se3_params(c: SE3Config, plant: QuadrotorConfig) -> tuple[float, ...]:
    """The parameters of :func:`se3_control` (41 floats) for the controller's model ``plant``."""
    J = inertia_matrix(plant)
    c1, c2 = c.cross_terms()
    return (plant.mass, plant.g, *(float(v) for v in J.ravel()), *c.kp_pos, *c.kd_pos, c.kp_att, c.kd_att,
            c1, c2, c.accel_min, c.heading_min, 1.0 if c.form == "full" else 0.0, *mixer_params(plant))


@dataclass(frozen=True)
class SE3Controller:
    """The geometric controller on SE(3) (:func:`se3_control`); ``plant`` is its model."""

    name: ClassVar[str] = "se3"
    Config: ClassVar[type] = SE3Config
    config: SE3Config
    plant: QuadrotorConfig
    e_rt_gain: float | None = None
    """Unused (the Section 1 forms are the integrator's); the registry passes it to every controller."""
    kernel: ClassVar[Any] = staticmethod(se3_control)
    params: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", se3_params(self.config, self.plant))

    def evaluate(self, q: tuple[Any, ...], r: Any, t: Any, ref: Any, xp: Any = None) -> ControlOutput:
        """``ref`` = (X, Y, Z, PSI) at r."""
        u, V, g, singular = se3_control(self.params, 0, q, ref[0], ref[1], ref[2], ref[3], r, t)
        return ControlOutput(u=u, V=V, g=g, singular=singular)

    def singular_reason(self, q: tuple[float, ...], ref: Any = None) -> str | None:
        """Why the thrust direction or the desired frame is undefined at q on ``ref``, or None."""
        if ref is None or not se3_control(self.params, 0, q, ref[0], ref[1], ref[2], ref[3], 0.0, 0.0)[3]:
            return None
        c = self.config
        no_heading_check = list(self.params)
        no_heading_check[22] = 0.0  # heading_min: is |A| alone below accel_min?
        if se3_control(no_heading_check, 0, q, ref[0], ref[1], ref[2], ref[3], 0.0, 0.0)[3]:
            return f"singular desired attitude: the demanded acceleration |A| is below accel_min = {c.accel_min:g} m/s^2"
        return (f"singular desired attitude: the demanded thrust axis b_3c is within heading_min = {c.heading_min:g} of "
                "the heading b_1d (|b_3c x b_1d| small: the desired yaw is undefined)")


# ----------------------------------------------------------------------------------- open loop


def parse_rotor_csv(data: bytes, file: str) -> tuple[tuple[float, ...], tuple[tuple[float, float, float, float], ...]]:
    """(t, w) of a rotor speed command table: a CSV file whose header names the columns ``t``
    (s), ``w1``, ``w2``, ``w3``, ``w4`` (rad/s), in any order (other columns are ignored), and one
    row per sample. Raises ValueError naming the file and line."""
    try:
        text = data.decode("utf-8-sig")
        rows = [(n, row) for n, row in enumerate(csv.reader(io.StringIO(text, newline="")), start=1)
                if row and any(c.strip() for c in row)]
    except UnicodeDecodeError as exc:
        raise ValueError(f"cannot read rotor command file '{file}': not UTF-8 text ({exc.reason})") from None
    except csv.Error as exc:
        raise ValueError(f"rotor command file '{file}' is not valid CSV: {exc}") from None
    if not rows:
        raise ValueError(f"rotor command file '{file}' is empty")
    header = [c.strip() for c in rows[0][1]]
    try:
        cols = [header.index(c) for c in ("t", "w1", "w2", "w3", "w4")]
    except ValueError:
        raise ValueError(f"rotor command file '{file}': the header {header} must name the columns t, w1, w2, w3, "
                         "w4") from None
    ts: list[float] = []
    ws: list[tuple[float, float, float, float]] = []
    for n, row in rows[1:]:
        try:
            v = [float(row[i]) for i in cols]
        except (ValueError, IndexError):
            raise ValueError(f"rotor command file '{file}', line {n}: {','.join(row)!r} has no numeric t, w1..w4") from None
        if not all(math.isfinite(x) for x in v):
            raise ValueError(f"rotor command file '{file}', line {n}: values must be finite")
        ts.append(v[0])
        ws.append((v[1], v[2], v[3], v[4]))
    return tuple(ts), tuple(ws)


class OpenLoopConfig(Strict):
    """Rotor speed commands replayed from a table (a flight log, another simulator's commands):
    inline (``t`` and ``w``) or a CSV file (``file``: columns t, w1, w2, w3, w4)."""

    type: Literal["open_loop"] = "open_loop"
    t: tuple[float, ...] | None = Field(None, description="sample times, s, strictly increasing (at least 2)")
    w: tuple[tuple[float, float, float, float], ...] | None = Field(
        None, description="commanded rotor speeds w1..w4 per sample, rad/s")
    file: str | None = Field(
        None, description="CSV file of the commands (header t, w1, w2, w3, w4; s and rad/s): an absolute path or "
                          "one relative to the scenario file's folder; its content is embedded in the run")

    _file_table: Any = PrivateAttr(None)
    """(t, w) read from ``file`` when the model was validated (see :mod:`eatrun.util.inputs`)."""

    @field_validator("file")
    @classmethod
    def _file(cls, v: str | None, info: ValidationInfo) -> str | None:
        return None if v is None else read_parsed(info, "controller.file", v, parse_rotor_csv, "rotor command")

    @model_validator(mode="after")
    def _check(self, info: ValidationInfo) -> OpenLoopConfig:
        if (self.t is None or self.w is None) == (self.file is None) or (self.t is None) != (self.w is None):
            raise ValueError("give the commands either inline (t: [...] and w: [[w1, w2, w3, w4], ...]) or as a CSV "
                             "file (file: commands.csv)")
        if self.file is not None:
            reader = (info.context or {}).get("inputs")
            table = reader.parsed.get(("controller.file", self.file)) if reader is not None else None
            if table is None:
                from eatrun.util.inputs import InputReader

                table = parse_rotor_csv(InputReader().read("controller.file", self.file), self.file)
            self._file_table = table
        t, w = self.table()
        if len(t) < 2 or len(w) != len(t):
            raise ValueError(f"the table needs at least 2 rows and one row of 4 speeds per time ({len(t)} times, "
                             f"{len(w)} rows)")
        for k in range(1, len(t)):
            if not t[k] > t[k - 1]:
                raise ValueError(f"t must increase strictly: row {k + 1} has t = {t[k]:g} after {t[k - 1]:g}")
        for k, row in enumerate(w):
            if min(row) < 0:
                raise ValueError(f"rotor speeds must be >= 0 rad/s: row {k + 1} is {list(row)}")
        return self

    def table(self) -> tuple[tuple[float, ...], tuple[tuple[float, float, float, float], ...]]:
        """(t, w): the inline table or the file's."""
        if self.t is not None and self.w is not None:
            return self.t, self.w
        return self._file_table if self._file_table is not None else ((), ())


def open_loop_control(p: Any, o: int, q: Any, X: Any, Y: Any, Z: Any, PSI: Any, r: Any, t: Any) -> tuple[Any, Any, Any, Any]:
    """((w1, w2, w3, w4) at time t, V = 0, g = 0, singular = False). p[o] = n (rows), then the n
    times, then w1 (n values), w2, w3, w4. Linear interpolation; before t_0 and after t_(n-1) the
    end rows hold."""
    n = int(p[o])
    k = segment(p, o + 1, n - 1, t)
    t0, t1 = p[o + 1 + k], p[o + 2 + k]
    s = clip((t - t0) / (t1 - t0), 0.0, 1.0)
    b = o + 1 + n + k
    w1 = p[b] + s * (p[b + 1] - p[b])
    w2 = p[b + n] + s * (p[b + n + 1] - p[b + n])
    w3 = p[b + 2 * n] + s * (p[b + 2 * n + 1] - p[b + 2 * n])
    w4 = p[b + 3 * n] + s * (p[b + 3 * n + 1] - p[b + 3 * n])
    zero = 0.0 * s
    return (w1, w2, w3, w4), zero, zero, zero > 1.0


def open_loop_params(c: OpenLoopConfig) -> tuple[float, ...]:
    """The parameters of :func:`open_loop_control` (1 + 5 n floats)."""
    t, w = c.table()
    return (float(len(t)), *t, *(row[i] for i in range(4) for row in w))


@dataclass(frozen=True)
class OpenLoopController:
    """Replays a table of rotor speed commands (:func:`open_loop_control`)."""

    name: ClassVar[str] = "open_loop"
    Config: ClassVar[type] = OpenLoopConfig
    config: OpenLoopConfig
    plant: QuadrotorConfig | None = None
    """Unused: the commands are replayed whatever the model."""
    e_rt_gain: float | None = None
    kernel: ClassVar[Any] = staticmethod(open_loop_control)
    params: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", open_loop_params(self.config))

    def evaluate(self, q: tuple[Any, ...], r: Any, t: Any, ref: Any, xp: Any = None) -> ControlOutput:
        params = self.params if type(t) is float else np.asarray(self.params)  # index arrays need an array
        u, V, g, singular = open_loop_control(params, 0, q, ref[0], ref[1], ref[2], ref[3], r, t)
        return ControlOutput(u=u, V=V, g=g, singular=singular)

    def singular_reason(self, q: tuple[float, ...], ref: Any = None) -> str | None:
        """Never: replayed commands are always defined."""
        return None


SPEC = PlantSpec(QuadrotorPlant, {"flat_dynamic": FlatDynamicController, "se3": SE3Controller,
                                  "open_loop": OpenLoopController},
                 QUADROTOR_DEFAULTS, initial_error_keys=("x", "y", "z"))
"""The registry entry (``PLANTS``, ``plant.type: quadrotor``): the plant of
:mod:`eatrun.model.plants.quadrotor` with its three controllers (this module's and
:mod:`eatrun.model.plants.quadrotor_flat`'s)."""
