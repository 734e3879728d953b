"""Check the quadrotor plant against RotorPy's ``Multirotor`` on the same rotor speed commands.

Needs RotorPy (``pip install rotorpy``; meant for an optional extra ``eatrun[peers]``), so it is
a script, not part of the test suite. Both simulators get the same initial state and the same
rotor speed commands, held constant over each step of ``--dt`` (RotorPy's ``step`` holds them;
eatrun's plant is integrated over the same step by scipy's solve_ivp at tight tolerances) with
RotorPy's aerodynamics off (``aero=False``) and its motor noise 0. Printed: the largest position
(m), velocity (m/s), attitude (rad, angle of R_eatrun^T R_rotorpy) and rotor speed (rad/s)
deviations over the run.

    python benchmarks/check_rotorpy.py --preset crazyflie --duration 5 --dt 0.01
"""

from __future__ import annotations

import argparse
import copy
import math
import sys

import numpy as np
from scipy.integrate import solve_ivp

from eatrun.model.plants.quadrotor import QuadrotorConfig, hover_rotor_speed, quadrotor_params, quadrotor_rhs, quat_to_rot


def commands(p: QuadrotorConfig, t: float) -> np.ndarray:
    """A manoeuvre exercising every axis: hover speed with slow, unequal sinusoids per rotor."""
    w = hover_rotor_speed(p)
    return w * (1.0 + np.array([0.02 * math.sin(1.1 * t), 0.015 * math.sin(0.7 * t + 1.0),
                                0.02 * math.sin(0.9 * t + 2.0), 0.015 * math.sin(1.3 * t + 3.0)]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", choices=["crazyflie", "hummingbird"], default="crazyflie")
    ap.add_argument("--duration", type=float, default=5.0, help="s")
    ap.add_argument("--dt", type=float, default=0.01, help="command period, s")
    args = ap.parse_args()
    try:
        from rotorpy.vehicles.multirotor import Multirotor  # noqa: PLC0415 (optional peer)
        if args.preset == "crazyflie":
            from rotorpy.vehicles.crazyflie_params import quad_params  # noqa: PLC0415
        else:
            from rotorpy.vehicles.hummingbird_params import quad_params  # noqa: PLC0415
    except ImportError:
        print("RotorPy is not installed: pip install rotorpy (the eatrun[peers] extra)", file=sys.stderr)
        return 2
    qp = copy.deepcopy(quad_params)
    qp["motor_noise_std"] = 0.0
    p = QuadrotorConfig(preset=args.preset, c_D=(0.0, 0.0, 0.0))  # aero off on both sides
    pp = quadrotor_params(p)
    w0 = hover_rotor_speed(p)
    state = {"x": np.array([0.0, 0.0, 1.0]), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]),
             "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, w0)}
    vehicle = Multirotor(qp, initial_state=copy.deepcopy(state), control_abstraction="cmd_motor_speeds", aero=False,
                         integrator_kwargs={"method": "RK45", "rtol": 1e-10, "atol": 1e-12})
    y = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, w0, w0, w0, w0])
    worst = np.zeros(4)
    n = int(round(args.duration / args.dt))
    for k in range(n):
        t = k * args.dt
        a = commands(p, t)
        state = vehicle.step(state, {"cmd_motor_speeds": a}, args.dt)
        sol = solve_ivp(lambda _t, s, a=tuple(a): quadrotor_rhs(pp, 0, s, a), (t, t + args.dt), y,
                        rtol=1e-10, atol=1e-12, method="DOP853")
        y = sol.y[:, -1]
        qx, qy, qz, qw = state["q"]
        R_rp = np.array(quat_to_rot(qw, qx, qy, qz)).reshape(3, 3)
        R_ea = np.array(quat_to_rot(*y[6:10])).reshape(3, 3)
        angle = math.acos(min(1.0, max(-1.0, (np.trace(R_ea.T @ R_rp) - 1.0) / 2.0)))
        dev = (np.max(np.abs(y[0:3] - state["x"])), np.max(np.abs(y[3:6] - state["v"])), angle,
               np.max(np.abs(y[13:17] - state["rotor_speeds"])))
        worst = np.maximum(worst, dev)
    print(f"{args.preset}, {args.duration:g} s at dt = {args.dt:g} s: max deviation position {worst[0]:.3e} m, "
          f"velocity {worst[1]:.3e} m/s, attitude {worst[2]:.3e} rad, rotor speed {worst[3]:.3e} rad/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
