"""Speed of the quadrotor (issue 17): one run's real-time factor next to RotorPy's, and a 10,000-run sweep.

Prints, each figure with the machine's load average at the time (other work shares the cores
and inflates every figure):

(a) one 10 s run of ``scenarios/quadrotor_delayed.yaml`` under ``controller.type=se3`` (RotorPy's
    controller; the scenario's own is flat_dynamic, which (b) and (c) fly) (Hummingbird, NDEAT, the
    paper's sine at 1 m, 1 ms output samples), real-time factor RTF = simulated s / wall s:
    - eatrun's scipy engine (``eatrun.simulate``: LSODA, its time series and metrics), with the
      Python right-hand side (``simulation.rhs: python``, what ``eatrun simulate`` uses) and with
      the compiled one (``rhs: compiled``); best of ``BENCH_QUAD_SCIPY`` (default 3);
    - eatrun's compiled engine alone: ``kernel_spec`` + ``run_one``, DP5 at the scenario's rtol /
      atol with the metrics folded in at every sample, best of ``BENCH_QUAD_REPEATS`` (default 20);
    - RotorPy (when it imports: ``pip install 'eatrun[peers]'``, run this with that Python) flying
      the same reference (eatrun's sine path at r = t, yaw 0) with its ``SE3Control`` on its
      ``Multirotor`` (Hummingbird parameters) at 100 Hz, sequentially: ``Environment.run`` (its
      ``simulate()``, what RotorPy users call, with its IMU, mocap and null estimator), and a bare
      loop of ``controller.update`` + ``vehicle.step``; each with ``aero=True`` (RotorPy's default)
      and ``aero=False``; best of ``BENCH_QUAD_ROTORPY`` (default 3). Both simulators measured in
      this process, so the ratios compare like with like;
(b) ``BENCH_QUAD_RUNS`` (default 10,000) runs of quadrotor_delayed (10 s, NDEAT alone) through
    ``eatrun sweep --monte-carlo`` over the initial error (x uniform in [-2, -1] m, z in
    [-0.5, 0.5] m), the ``eatrun`` next to this Python, after an 8-run sweep that warms the
    numba cache: wall time (goal < 60 s on this 2-core machine), where it goes (the manifest's
    timings), peak resident memory (ru_maxrss of the sweep process, the largest child), and the
    integration cost per run per core;
(c) where one compiled run's time goes: ``run_one`` (best of ``BENCH_QUAD_REPEATS``) at the
    scenario's settings (rtol 1e-8, 1 ms samples) and with 10 ms samples and/or rtol 1e-6 (the
    scenario is not changed: these say what the 60 s goal would need), with the loop evaluations
    and the cost per evaluation.

Run: ``/work/venvs/peers/bin/python benchmarks/bench_quadrotor.py`` (about 4-8 minutes with
10,000 runs on a loaded machine); ``BENCH_QUAD_RUNS=500`` for a quick look; ``--only a`` or
``--only b`` / ``--only c`` for one part.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "quadrotor_delayed.yaml"
CORES = os.cpu_count() or 1
EATRUN = shutil.which("eatrun", path=os.path.dirname(sys.executable)) or "eatrun"
N_RUNS = int(os.environ.get("BENCH_QUAD_RUNS", "10000"))
N_REPEATS = int(os.environ.get("BENCH_QUAD_REPEATS", "20"))
N_SCIPY = int(os.environ.get("BENCH_QUAD_SCIPY", "3"))
N_ROTORPY = int(os.environ.get("BENCH_QUAD_ROTORPY", "3"))
DRAWS = ("initial.error.x=uniform(-2,-1)", "initial.error.z=uniform(-0.5,0.5)")


def load() -> str:
    """The load averages (1, 5, 15 min) and the core count, for the line of every figure."""
    a, b, c = os.getloadavg()
    return f"[load {a:.2f} {b:.2f} {c:.2f} on {CORES} cores]"


def best(fn: Any, repeats: int) -> float:
    """The shortest wall time of ``repeats`` calls of fn, s."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


# ----------------------------------------------------------------------------------------------- (a)


def eatrun_scipy(duration: float) -> dict[str, float]:
    """Wall time of one ``eatrun.simulate`` per right-hand side (the scipy engine), s."""
    import eatrun

    out = {}
    for rhs in ("python", "compiled"):
        sc = eatrun.load_scenario(SCENARIO, overrides={"simulation.rhs": rhs, "controller.type": "se3"})
        run = eatrun.simulate(sc)  # the first call compiles or loads what it needs
        assert run.status == "completed", run.status
        out[rhs] = best(lambda sc=sc: eatrun.simulate(sc), N_SCIPY)
    return out


def eatrun_compiled(rtol: float | None = None, output_dt: float | None = None,
                    controller: str | None = None) -> tuple[float, float, dict[str, float]]:
    """(duration s, best wall time s of run_one, counters) of the compiled DP5 kernel, at the
    scenario's rtol, output_dt and controller unless given."""
    from eatrun.engine import compiled as C
    from eatrun.scenario.build import build_loop, initial_state
    from eatrun.scenario.load import load_scenario
    from eatrun.sweeps.tasks import step_grid

    s = load_scenario(SCENARIO, [f"controller.type={controller}"] if controller else []).scenario
    loop = build_loop(s)
    sim = s.simulation
    spec = C.kernel_spec(loop, sim.divergence_bound, rtol or sim.rtol, sim.atol, sim.max_step, sim.max_steps,
                         sim.duration, s.initial.r0)
    assert spec is not None, "quadrotor_delayed has no compiled kernel"
    y0 = initial_state(s, loop)
    dt, n_steps, every = step_grid(sim.duration, output_dt or sim.output_dt, "dp5")
    M, yk = np.zeros(C.N_M), np.zeros(len(y0))
    C.run_one(spec, y0, spec.F, 0.0, dt, n_steps, every, s.metrics.tolerance, M, yk, C.SCHEME_DP5)  # load / compile
    wall = best(lambda: C.run_one(spec, y0, spec.F, 0.0, dt, n_steps, every, s.metrics.tolerance, M, yk,
                                  C.SCHEME_DP5), N_REPEATS)
    counts = {"nfev": M[C.M_NFEV], "steps": M[C.M_N_STEPS], "rejected": M[C.M_N_REJECTED],
              "samples": M[C.M_N_SAMPLES]}
    return sim.duration, wall, counts


class EatrunReference:
    """RotorPy's trajectory interface (``update(t) -> flat outputs``) over eatrun's reference of
    quadrotor_delayed at r = t: position and its derivatives to snap, yaw and its two derivatives."""

    def __init__(self) -> None:
        from eatrun.scenario.build import build_loop
        from eatrun.scenario.load import load_scenario

        self.path = build_loop(load_scenario(SCENARIO).scenario).path

    def update(self, t: float) -> dict[str, Any]:
        X, Y, Z, PSI = self.path.flat(float(t), 4, None)
        d = [np.array([X[k], Y[k], Z[k]], dtype=float) for k in range(5)]
        return {"x": d[0], "x_dot": d[1], "x_ddot": d[2], "x_dddot": d[3], "x_ddddot": d[4],
                "yaw": float(PSI[0]), "yaw_dot": float(PSI[1]), "yaw_ddot": float(PSI[2])}


def rotorpy_runs(duration: float) -> dict[str, tuple[float, float]] | str:
    """{case: (best wall s, largest position error m over the run)} of RotorPy, or why not."""
    try:
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.environments import Environment
        from rotorpy.vehicles.hummingbird_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
        from rotorpy.world import World
    except ImportError as exc:
        return f"RotorPy does not import here ({exc}); run this with the Python of pip install 'eatrun[peers]'"
    import copy

    from eatrun.scenario.build import build_loop, initial_state
    from eatrun.scenario.load import load_scenario

    s = load_scenario(SCENARIO).scenario
    q0 = initial_state(s, build_loop(s))  # eatrun's start: (x, v, qw qx qy qz, Omega, rotor speeds)
    state0 = {"x": np.array(q0[0:3]), "v": np.array(q0[3:6]), "q": np.array([q0[7], q0[8], q0[9], q0[6]]),
              "w": np.array(q0[10:13]), "wind": np.zeros(3), "rotor_speeds": np.array(q0[13:17])}
    traj = EatrunReference()
    world = World.empty((-20.0, 20.0, -20.0, 20.0, -20.0, 20.0))
    out: dict[str, tuple[float, float]] = {}
    for aero in (True, False):
        qp = copy.deepcopy(quad_params)

        def environment(qp: dict = qp, aero: bool = aero) -> float:
            vehicle = Multirotor(qp, initial_state=copy.deepcopy(state0), aero=aero)
            env = Environment(vehicle=vehicle, controller=SE3Control(qp), trajectory=traj, world=world, sim_rate=100)
            res = env.run(t_final=duration, terminate=False, plot=False, animate_bool=False, verbose=False)
            assert res["time"][-1] >= duration - 1e-9, f"RotorPy stopped at {res['time'][-1]} s: {res['exit']}"
            return float(np.max(np.linalg.norm(res["state"]["x"] - res["flat"]["x"], axis=1)[-300:]))

        def loop(qp: dict = qp, aero: bool = aero) -> float:
            vehicle = Multirotor(qp, initial_state=copy.deepcopy(state0), aero=aero)
            ctrl = SE3Control(qp)
            state, dt, err = copy.deepcopy(state0), 0.01, 0.0
            for k in range(int(round(duration / dt))):
                flat = traj.update(k * dt)
                state = vehicle.step(state, ctrl.update(k * dt, state, flat), dt)
                if k * dt >= duration - 3.0:
                    err = max(err, float(np.linalg.norm(state["x"] - traj.update((k + 1) * dt)["x"])))
            return err

        for name, fn in (("Environment.run", environment), ("step loop", loop)):
            errs: list[float] = []
            wall = best(lambda fn=fn, errs=errs: errs.append(fn()), N_ROTORPY)
            out[f"{name}, aero={aero}"] = (wall, errs[-1])
    return out


def part_a() -> None:
    """(a): the real-time factors and their ratios."""
    import importlib.metadata as md

    dur, kernel, counts = eatrun_compiled(controller="se3")  # RotorPy's controller, like for like
    print(f"(a) one {dur:g} s run of quadrotor_delayed under --set controller.type=se3 (Hummingbird, NDEAT, 1 ms "
          f"samples), real-time factor RTF = simulated / wall time:")
    rtf_k = dur / kernel
    print(f"    eatrun compiled DP5 (kernel_spec + run_one, metrics at every sample; best of {N_REPEATS}): "
          f"{kernel * 1e3:.1f} ms wall, RTF {rtf_k:.0f}; {counts['steps']:.0f} steps "
          f"({counts['rejected']:.0f} rejected), {counts['nfev']:.0f} loop evaluations, "
          f"{counts['samples']:.0f} samples {load()}")
    sc = eatrun_scipy(dur)
    for rhs, wall in sc.items():
        print(f"    eatrun scipy engine (eatrun.simulate, LSODA, rhs {rhs}; best of {N_SCIPY}): {wall:.3f} s wall, "
              f"RTF {dur / wall:.1f} {load()}")
    rp = rotorpy_runs(dur)
    if isinstance(rp, str):
        print(f"    RotorPy: skipped: {rp}")
        return
    print(f"    RotorPy {md.version('rotorpy')} (SE3Control, 100 Hz, sequential, the same reference; best of {N_ROTORPY}):")
    for case, (wall, err) in rp.items():
        print(f"      {case:28s} {wall:.3f} s wall, RTF {dur / wall:.2f}; position error over the last 3 s "
              f"<= {err:.3f} m {load()}")
    ref_case = "Environment.run, aero=True"
    rtf_rp = dur / rp[ref_case][0]
    print(f"    ratios to RotorPy's {ref_case} (RTF {rtf_rp:.2f}): eatrun compiled DP5 {rtf_k / rtf_rp:.0f}x, "
          + ", ".join(f"scipy engine rhs {rhs} {dur / w / rtf_rp:.2f}x" for rhs, w in sc.items())
          + "; to its bare step loop with aero=False "
          + f"(RTF {dur / rp['step loop, aero=False'][0]:.2f}): compiled {rtf_k / (dur / rp['step loop, aero=False'][0]):.0f}x")


def part_c() -> None:
    """(c): one compiled run at the scenario's settings and with fewer samples or a looser rtol."""
    print("(c) one compiled DP5 run (run_one) by settings (the scenario: rtol 1e-8, atol 1e-10, 1 ms samples):")
    base = None
    for rtol, out in ((None, None), (None, 0.01), (1e-6, None), (1e-6, 0.01)):
        _, wall, n = eatrun_compiled(rtol, out)
        base = base or wall
        print(f"    rtol {rtol or 1e-8:g}, samples every {(out or 0.001) * 1e3:g} ms: {wall * 1e3:5.1f} ms "
              f"({wall / base:.2f}x), {n['steps']:.0f} steps, {n['nfev']:.0f} loop evaluations, "
              f"{wall / n['nfev'] * 1e9:.0f} ns each {load()}")


# ----------------------------------------------------------------------------------------------- (b)


def sweep(n: int, out: Path) -> tuple[float, dict, str]:
    """Run ``eatrun sweep`` of n runs; (wall s, manifest, stderr)."""
    cmd = [EATRUN, "sweep", str(SCENARIO), "--methods", "ndeat", "--monte-carlo", str(n), "--seed", "1",
           *(a for d in DRAWS for a in ("--draw", d)), "--out", str(out)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"eatrun sweep failed ({proc.returncode}):\n{proc.stderr}")
    return wall, json.loads((out / "manifest.json").read_text()), proc.stderr


def part_b() -> None:
    """(b): the sweep's wall time, memory and per-run cost."""
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        sweep(8, work / "warm")  # the numba cache warm for the subprocess
        print(f"(b) eatrun sweep scenarios/quadrotor_delayed.yaml --methods ndeat --monte-carlo {N_RUNS} "
              f"--draw {DRAWS[0]!r} --draw {DRAWS[1]!r} ({EATRUN}), started {load()}")
        c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        wall, man, _ = sweep(N_RUNS, work / "big")
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t = man["timings_s"]
        cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
        per_core = t["tasks"] * CORES / N_RUNS
        import pyarrow.parquet as pq

        table = pq.read_table(work / "big" / "sweep.parquet", columns=["status", "engine"])
        statuses = dict(zip(*np.unique(np.asarray(table.column("status").to_pylist()), return_counts=True)))
        engines = sorted(set(table.column("engine").to_pylist()))
        print(f"    {wall:.1f} s wall (goal < 60 s), engine {man.get('engine')}; validate {t['validate']:.1f} s, "
              f"build {t['build']:.1f} s, integrate {t['tasks']:.1f} s, write {t['write']:.1f} s, start-up and imports "
              f"{wall - man['wall_time_s']:.1f} s; ended {load()}")
        print(f"    integration {per_core * 1e3:.1f} ms per run per core ({t['tasks']:.1f} s x {CORES} cores / {N_RUNS}); "
              f"CPU time of the sweep and its children {cpu:.1f} s = {cpu / N_RUNS * 1e3:.1f} ms per run "
              f"(wall x cores / CPU = {wall * CORES / cpu:.2f}: above 1, other processes had the cores)")
        print(f"    peak memory: {c1.ru_maxrss / 1024:.0f} MiB (ru_maxrss of the largest child process); "
              f"runs by status {({str(k): int(v) for k, v in statuses.items()})}, row engines {engines}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=["a", "b", "c"], default=None)
    args = ap.parse_args()
    print(f"python {sys.executable}; eatrun {ROOT}; {time.strftime('%Y-%m-%d %H:%M:%S')} {load()}")
    if args.only in (None, "a"):
        part_a()
    if args.only in (None, "c"):
        part_c()
    if args.only in (None, "b"):
        part_b()
    print(f"done {load()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
