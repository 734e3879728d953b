"""Speed and memory of sweeps (issue 7), against a plain C RK4 loop of the same closed loop.

Prints:

(a) the per-run cost of a plain C RK4 loop of the Table 1 PVTOL closed loop (sine path,
    flat_linear controller with the paper's K_o and P = lyapunov_P(K_o), NDEAT, saturation
    T_d in [0, 16] N and u2 in [-1, 1]; dt = 1 ms, 7.5 s), written here as C source, compiled
    with the system ``cc -O2`` and timed through ctypes; its final state is checked against
    the numba kernel's;
    and the kernels of both batch schemes on one core against it: ``rk4`` (the same RK4 loop,
    metrics on) and ``dp5`` (Dormand-Prince 5(4) at the scenario's rtol = 1e-8 / atol = 1e-10,
    the sweep default), with their right-hand-side calls and their position error against a
    DOP853 run at rtol 1e-12; then the loop's own DP5 integrator (``eatrun.engine.compiled.perloop``,
    ``ev`` inlined; compiled here if numba's cache lacks it) against the shared one, A/B in the
    same seconds, with the check that both give the same metrics and final state to the bit;
(b) 10,000 such runs (one method, metrics only): each kernel alone (``run_batch`` on 2 cores)
    and the whole ``eatrun sweep --monte-carlo 10000`` command (dp5, twice), with the per-core ratio
    to C (goals: under 15 s, at most 2x C per core); dp5 on the shared and on the per-loop
    integrator (``EATRUN_PERLOOP=0`` / default), the sweeps alternating;
(c) the peak memory of that sweep process (goal < 2 GiB);
(d) the time from starting ``eatrun sweep`` (1,000 runs, warm numba cache) to its first saved
    rows (goal < 2 s), and where that time goes;
(e) 10,000-run sweeps of ``unicycle_circle`` and of ``pvtol_delayed`` with gusts and random wind,
    with ``actuator_lag`` and with ``delay`` (compiled since session 8; a loop the kernels do not cover runs BENCH_SCIPY_RUNS on scipy), each per
    simulated second against the Table 1 sweep (goal <= 3x), both on the shared integrator
    (``EATRUN_PERLOOP=0``, so no background compile runs meanwhile); also the C DP5 program of
    ``../shared/perf`` next to the DP5 kernel (goal: kernel <= 1.5x);
(f) first use: a 1,000-run Table 1 sweep with empty kernel and numba caches (goal < 15 s);
(g) ``eatrun simulate scenarios/pvtol_delayed.yaml`` as a whole process, bytecode cached (goal <= 0.67 s).

Run: ``python benchmarks/bench_sweep.py`` (about 6 minutes; ``BENCH_PERTURBED_RUNS`` and
``BENCH_SCIPY_RUNS`` change the run counts of (e)), ``--only-first [K]`` for (d) alone (K
repeats, default 2), or ``--only-ab`` for (a) and (b) alone. Timings are the best of a few
repeats where cheap; other work on the machine inflates all of them. The sweeps run the ``eatrun`` next to this Python.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "pvtol_delayed.yaml"
N_BIG = 10_000
N_FIRST = 1_000
CORES = os.cpu_count() or 1
EATRUN = shutil.which("eatrun", path=os.path.dirname(sys.executable)) or "eatrun"

C_SOURCE = r"""
#include <math.h>
/* The Table 1 PVTOL closed loop: plant eq. (3), flat_linear controller eq. (4)-(6), sine path on
   the x axis, NDEAT rate law sigma = 1 - k_sigma g, input scale and saturation of (u1, T_d, u2). */
typedef struct {
    double A, w, x0, y0;                      /* path: x = x0 + A sin(w r), y = y0 */
    double m, g, kt, ks, wn2, K0, K1, K2, K3;  /* controller's model and gains */
    double P[16];                             /* Lyapunov matrix, row-major */
    double pm, pg, pwn2, pks, pkt;            /* true plant */
    double ksig;                              /* k_sigma */
    double gain[3], lo[3], hi[3];             /* (1 + delta), limits of u1, T_d, u2 */
} Par;

static void f(const Par *p, const double *y, double *dy) {
    double r = y[8], A = p->A, w = p->w;
    double s = sin(w * r), c = cos(w * r);
    double X0 = A * s + p->x0, X1 = A * w * c, X2 = -A * w * w * s, X3 = -A * w * w * w * c;
    double X4 = A * w * w * w * w * s, Y0 = p->y0;
    double m = p->m, k_t = p->kt, k_s = p->ks, wn2 = p->wn2;
    double x = y[0], xd = y[1], yy = y[2], yd = y[3], th = y[4], om = y[5], T = y[6], Td = y[7];
    double st = sin(th), ct = cos(th), Tdot = -k_t * (T - Td), sT = st * T, cT = ct * T;
    double ex0 = x - X0, ex1 = xd - X1, ex2 = -sT / m - X2, ex3 = -(cT * om + st * Tdot) / m - X3;
    double ey0 = yy - Y0, ey1 = yd, ey2 = -p->g + cT / m, ey3 = (-sT * om + ct * Tdot) / m;
    double vx = X4 + p->K0 * ex0 + p->K1 * ex1 + p->K2 * ex2 + p->K3 * ex3;
    double vy = p->K0 * ey0 + p->K1 * ey1 + p->K2 * ey2 + p->K3 * ey3;
    double w2 = om * om;
    double wx = vx - (sT * w2 - 2.0 * ct * om * Tdot + k_t * st * Tdot + wn2 * st * cT) / m;
    double wy = vy - (-cT * w2 + wn2 * st * sT - 2.0 * st * om * Tdot - k_t * ct * Tdot) / m;
    double u1 = m * (-st * wx + ct * wy) / k_t, u2 = -m * (ct * wx + st * wy) / (k_s * T * T);
    const double *P = p->P;
    double px0 = P[0] * ex0 + P[1] * ex1 + P[2] * ex2 + P[3] * ex3;
    double px1 = P[4] * ex0 + P[5] * ex1 + P[6] * ex2 + P[7] * ex3;
    double px2 = P[8] * ex0 + P[9] * ex1 + P[10] * ex2 + P[11] * ex3;
    double px3 = P[12] * ex0 + P[13] * ex1 + P[14] * ex2 + P[15] * ex3;
    double g = -2.0 * (X1 * px0 + X2 * px1 + X3 * px2 + X4 * px3); /* y_des is constant */
    double a[3] = {u1 * p->gain[0], Td * p->gain[1], u2 * p->gain[2]};
    for (int i = 0; i < 3; i++) { if (a[i] < p->lo[i]) a[i] = p->lo[i]; else if (a[i] > p->hi[i]) a[i] = p->hi[i]; }
    dy[0] = xd; dy[1] = -st * T / p->pm; dy[2] = yd; dy[3] = -p->pg + ct * T / p->pm;
    dy[4] = om; dy[5] = -p->pwn2 * st + p->pks * T * a[2]; dy[6] = -p->pkt * (T - a[1]); dy[7] = a[0];
    dy[8] = 1.0 - p->ksig * g;
}

void run(const Par *p, const double *y0, double dt, long n_steps, double *yout) {
    double y[9], k1[9], k2[9], k3[9], k4[9], yt[9], h2 = 0.5 * dt;
    for (int i = 0; i < 9; i++) y[i] = y0[i];
    for (long k = 0; k < n_steps; k++) {
        f(p, y, k1);
        for (int i = 0; i < 9; i++) yt[i] = y[i] + h2 * k1[i];
        f(p, yt, k2);
        for (int i = 0; i < 9; i++) yt[i] = y[i] + h2 * k2[i];
        f(p, yt, k3);
        for (int i = 0; i < 9; i++) yt[i] = y[i] + dt * k3[i];
        f(p, yt, k4);
        for (int i = 0; i < 9; i++) y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    for (int i = 0; i < 9; i++) yout[i] = y[i];
}
"""


def best(fn, repeats: int) -> float:  # type: ignore[no-untyped-def]
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def kernel_case():  # type: ignore[no-untyped-def]
    from eatrun.engine import compiled as C
    from eatrun.model.plants.pvtol import lyapunov_P
    from eatrun.scenario.build import build_loop, initial_state
    from eatrun.scenario.load import load_scenario

    s = load_scenario(SCENARIO).scenario
    assert s.tracking.method == "ndeat" and s.path.type == "sine"
    loop = build_loop(s)
    sim = s.simulation
    spec = C.kernel_spec(loop, sim.divergence_bound, sim.rtol, sim.atol, sim.max_step, sim.max_steps, sim.duration,
                         s.initial.r0)
    P = lyapunov_P(tuple(s.controller.K_o), s.controller.q_scale)
    assert np.allclose(np.asarray(loop.controller.params[9:25]), P.ravel(), rtol=0, atol=0)
    return C, s, spec, initial_state(s, loop), loop


def c_parameters(loop) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The C loop's Par struct from the components' own parameter vectors."""
    gains = np.ones(3)
    for w in loop.pre:
        gains *= np.asarray(w.gains, dtype=float)
    lo, hi = np.full(3, -np.inf), np.full(3, np.inf)
    for w in loop.sat:
        for i, a, b in w.limits:
            lo[i], hi[i] = a, b
    assert loop.path.params[4] == 0.0  # sine on the x axis, as the C code assumes
    return np.concatenate([loop.path.params[:4], loop.controller.params[:25], loop.plant.params,
                           [loop.rate.k_sigma], gains, lo, hi]).astype(float)


SAMPLES_EVALUATED = """
#ifdef EVAL_SAMPLES   /* as the kernel does: the loop evaluated at each sample (all 9 components) */
                { double o[NS], acc = 0.0; rhs(ts, v, mode, o);
                  for (int j = 0; j < NS; j++) acc += o[j];
                  eval_sink += acc; R->nfev++; }
#endif"""
"""Inserted into pvtol_dp5.c after a sample's interpolation (built with -DALL9 -DEVAL_SAMPLES):
the C program then also evaluates the closed loop at each of the 7,501 samples, as the kernel
does for the metrics that need V, sigma and u (the job done like for like)."""


def c_dp5(workdir: Path, like_kernel: bool = False) -> tuple[float, int]:
    """Seconds per run and right-hand-side calls of ../shared/perf/pvtol_dp5.c (scipy RK45's
    algorithm in C, the Table 1 NDEAT case), built here with cc -O2; ``like_kernel``: with the
    loop also evaluated at every sample (:data:`SAMPLES_EVALUATED`)."""
    src = ROOT.parent / "shared" / "perf" / "pvtol_dp5.c"
    exe = workdir / ("pvtol_dp5_samples" if like_kernel else "pvtol_dp5")
    flags: list[str] = []
    if like_kernel:
        anchor = "#ifdef ALL9\n                for (int c = 0; c < NC; c++) series[ns][c] = v[c];\n#endif"
        text = src.read_text()
        if anchor not in text:
            raise SystemExit(f"{src}: the sample loop changed; update SAMPLES_EVALUATED's anchor")
        text = text.replace(anchor, anchor + SAMPLES_EVALUATED).replace(
            "typedef struct { long nfev", "static volatile double eval_sink;\ntypedef struct { long nfev", 1)
        src = workdir / "pvtol_dp5_samples.c"
        src.write_text(text)
        flags = ["-DALL9", "-DEVAL_SAMPLES"]
    subprocess.run(["cc", "-O2", *flags, f"-I{ROOT.parent / 'shared' / 'perf'}", "-o", str(exe), str(src), "-lm"],
                   check=True)
    runs = []
    for _ in range(3):
        out = subprocess.run([str(exe), "500", "1"], capture_output=True, text=True, check=True).stdout.split("\n")
        runs.append((float(out[1].split()[0]), int(out[1].split()[1])))
    return min(runs)


def c_library(workdir: Path) -> ctypes.CDLL:
    src, lib = workdir / "pvtol_rk4.c", workdir / "pvtol_rk4.so"
    src.write_text(C_SOURCE)
    subprocess.run(["cc", "-O2", "-shared", "-fPIC", "-o", str(lib), str(src), "-lm"], check=True)
    return ctypes.CDLL(str(lib))


def part_a(C, spec, y0, loop, workdir: Path) -> float:  # type: ignore[no-untyped-def]
    par = c_parameters(loop)
    lib = c_library(workdir)
    dp = ctypes.POINTER(ctypes.c_double)
    lib.run.argtypes = [dp, dp, ctypes.c_double, ctypes.c_long, dp]
    yc = np.zeros(9)
    args = (par.ctypes.data_as(dp), np.ascontiguousarray(y0).ctypes.data_as(dp), 1e-3, 7500, yc.ctypes.data_as(dp))
    lib.run(*args)
    n = 1000
    per_run = best(lambda: [lib.run(*args) for _ in range(n)], 3) / n
    M, yk = np.zeros(C.N_M), np.zeros(9)
    C.run_one(spec, y0, spec.F, 0.0, 1e-3, 7500, 1, 0.05, M, yk, C.SCHEME_RK4)
    diff = float(np.max(np.abs(yc - yk)))
    print(f"(a) C RK4 loop (cc -O2), PVTOL 7.5 s at dt = 1 ms: {per_run * 1e3:.2f} ms per run on one core "
          f"(best of 3 x {n}); final state vs the numba RK4 kernel: max |diff| = {diff:.2e} (the kernel's sin and "
          f"cos are fdlibm's, within 2 ulp of libm's)")
    c5, c5_calls = c_dp5(workdir)
    print(f"    C DP5 (../shared/perf/pvtol_dp5.c, scipy RK45's algorithm, cc -O2): {c5 * 1e3:.2f} ms per run, "
          f"{c5_calls} right-hand-side calls (it interpolates the samples without evaluating the loop there)")
    assert diff < 1e-9, "the C loop and the kernel disagree"
    from scipy.integrate import solve_ivp

    G = np.array([np.inf])
    t = np.round(np.arange(7501) * 1e-3, 12)
    ref = solve_ivp(lambda tt, y: C.rhs(spec, tt, y, spec.F, G), (0.0, 7.5), y0, method="DOP853", rtol=1e-12,
                    atol=1e-14, t_eval=t).y
    for name, scheme in C.SCHEMES.items():
        one = best(lambda: C.run_one(spec, y0, spec.F, 0.0, 1e-3, 7500, 1, 0.05, M, yk, scheme), 20)
        Ys = np.zeros((9, t.size))
        C.run_one_samples(spec, y0, spec.F, 0.0, 1e-3, 7500, 1, Ys, scheme)
        err = float(np.max(np.hypot(Ys[0] - ref[0], Ys[2] - ref[2])))
        vs = f"{one / per_run:.2f}x C RK4" + (f", {one / c5:.2f}x C DP5 (goal <= 1.5x)" if name == "dp5" else "")
        print(f"    numba {name} kernel, one run on one core (run_one, metrics on): {one * 1e3:.2f} ms = "
              f"{vs}; {int(M[C.M_NFEV])} loop evaluations (steps and samples); position error {err:.1e} m")
        if name == "dp5":  # the two do different jobs: the metrics need V, sigma and u at every sample
            n_k, n_c = int(M[C.M_NFEV]), int(c5_calls)
            print(f"      per loop evaluation: kernel {one / n_k * 1e9:.0f} ns ({n_k} = {n_k - 7500} for the steps + 7500 "
                  f"at the samples: V, sigma, u and the clipping the metrics fold), C {c5 / n_c * 1e9:.0f} ns ({n_c}, "
                  f"none at the samples: it folds position metrics only) = {one / n_k / (c5 / n_c):.2f}x; the kernel's "
                  f"steps alone would cost about {(n_k - 7500) * one / n_k / c5:.2f}x C DP5")
            c5s, c5s_calls = c_dp5(workdir, like_kernel=True)
            print(f"      C DP5 evaluating the loop at every sample as well (like for like): {c5s * 1e3:.2f} ms per run, "
                  f"{c5s_calls} right-hand-side calls; the shared kernel = {one / c5s:.2f}x it")
            part_a_perloop(C, spec, y0, one, c5, c5_calls, M, yk, c5s)
    return per_run


def part_a_perloop(C, spec, y0, shared_one: float, c5: float, c5_calls: int, M_shared, y_shared,  # type: ignore[no-untyped-def]
                   c5_samples: float) -> None:
    """(a) the loop's own DP5 integrator (eatrun.engine.compiled.perloop: ev inlined) beside the shared one."""
    from eatrun.engine.compiled import perloop
    from eatrun.engine.compiled.generate import load

    t0 = time.perf_counter()
    own = perloop.cached(spec.key)
    how = "loaded from numba's cache"
    if own is None:
        own, how = perloop.compile_now(spec.key), "compiled (cold)"
    took = time.perf_counter() - t0
    mod, I = load(spec.key), C.structure_ints(spec.key)
    shared = C.rows_kernel(C.SCHEME_DP5)
    Y0, F, tol = y0[None, :].copy(), spec.F[None, :].copy(), np.array([0.05])
    M1, Y1, M2, Y2 = np.zeros((1, C.N_M)), np.zeros((1, 9)), np.zeros((1, C.N_M)), np.zeros((1, 9))
    a, b = [], []
    for _ in range(3):  # A/B in the same seconds
        a.append(best(lambda: shared(mod.ev, mod.vw, Y0, I, F, 0.0, 1e-3, 7500, 1, tol, M1, Y1), 20))
        b.append(best(lambda: own(Y0, I, F, 0.0, 1e-3, 7500, 1, tol, M2, Y2), 20))
    sh, pl = min(a), min(b)
    same = np.array_equal(M1.view(np.int64), M2.view(np.int64)) and np.array_equal(Y1.view(np.int64),
                                                                                   Y2.view(np.int64))
    n_k = int(M2[0, C.M_NFEV])
    print(f"    numba dp5 per-loop kernel (ev inlined; {how} in {took:.2f} s): {pl * 1e3:.2f} ms per run against the "
          f"shared {sh * 1e3:.2f} ms ({sh / pl:.2f}x faster) = {pl / c5:.2f}x C DP5 (goal <= 1.5x); per loop "
          f"evaluation {pl / n_k * 1e9:.0f} ns = {pl / n_k / (c5 / c5_calls):.2f}x C's; metrics and final state "
          f"{'bit-identical to' if same else 'DIFFERENT from'} the shared kernel's; like for like (C evaluating the "
          f"samples too) {pl / c5_samples:.2f}x")


def part_b_kernel(C, spec, y0, c_per_run: float, scheme: str, label: str = "") -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(7)
    Y0 = np.repeat(y0[None, :], N_BIG, axis=0)
    Y0[:, 0] += rng.uniform(-0.5, 0.5, N_BIG)  # different runs (x offsets about the Table 1 start)
    F = np.repeat(spec.F[None, :], N_BIG, axis=0)
    tol = np.full(N_BIG, 0.05)
    M, Yout = np.zeros((N_BIG, C.N_M)), np.zeros_like(Y0)
    code = C.SCHEMES[scheme]
    C.run_batch(spec, Y0[:4], F[:4], 0.0, 1e-3, 10, 1, tol[:4], M[:4], Yout[:4], code)
    t0, c0 = time.perf_counter(), time.process_time()
    C.run_batch(spec, Y0, F, 0.0, 1e-3, 7500, 1, tol, M, Yout, code)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    per_core = wall * CORES / N_BIG
    print(f"(b) {N_BIG} runs through run_batch alone, {scheme}{label} ({CORES} cores, numba threads): {wall:.1f} s wall, "
          f"{per_core * 1e3:.2f} ms per run per core = {per_core / c_per_run:.2f}x C per core "
          f"(C itself would need {c_per_run * N_BIG / CORES:.1f} s on {CORES} cores)")
    print(f"    CPU time {cpu:.1f} s = {cpu / N_BIG * 1e3:.2f} ms per run = {cpu / N_BIG / c_per_run:.2f}x C; "
          f"on {CORES} otherwise idle cores that is {cpu / CORES:.1f} s wall "
          f"(wall x cores / CPU = {wall * CORES / cpu:.2f}: above 1, other processes had the cores)")


def run_sweep_cli(n: int, out: Path, watch_first: bool = False, scenario: Path = SCENARIO,
                  extra: tuple[str, ...] = (), env: dict[str, str] | None = None,
                  draws: tuple[str, ...] = ("initial.error.x=uniform(-2,2)", "initial.error.y=uniform(-0.5,0.5)"),
                  ) -> tuple[float, float | None, int, dict]:
    cmd = [EATRUN, "sweep", str(scenario), "--methods", "ndeat", "--monte-carlo", str(n), "--seed", "1",
           *(a for d in draws for a in ("--draw", d)), *extra, "--out", str(out)]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env={**os.environ, **env} if env else None)
    first = None
    partial = out / ".partial"
    while proc.poll() is None:
        if watch_first and first is None and partial.is_dir() and any(partial.glob("rows-*.parquet")):
            first = time.perf_counter() - t0
        time.sleep(0.005)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode() if proc.stderr else ""
    if proc.returncode != 0:
        raise SystemExit(f"eatrun sweep failed ({proc.returncode}):\n{err}")
    manifest = json.loads((out / "manifest.json").read_text())
    return wall, first, proc.returncode, manifest


def part_d(work: Path, repeats: int) -> None:
    firsts = []
    for k in range(repeats):
        _, first, _, man1 = run_sweep_cli(N_FIRST, work / f"first{k}", watch_first=True)
        firsts.append((first or float("nan"), man1))
    first, man1 = min(firsts, key=lambda x: x[0])
    t1 = man1["timings_s"]
    others = ", ".join(f"{f:.2f}" for f, _ in firsts)
    print(f"(d) eatrun sweep of {N_FIRST} runs, fresh process, warm numba cache: first rows saved after "
          f"{first:.2f} s (best of {repeats}: {others}; goal < 2 s); of which validating every run "
          f"{t1['validate']:.2f} s; whole sweep {man1['wall_time_s']:.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only-first", type=int, nargs="?", const=2, default=None, metavar="K",
                    help="measure (d) alone, K times (default 2)")
    ap.add_argument("--only-ab", action="store_true", help="measure (a) and (b) alone")
    ap.add_argument("--only-g", action="store_true", help="measure (g) alone, beside the C DP5 program (load)")
    args = ap.parse_args()
    if args.only_first is not None:
        with tempfile.TemporaryDirectory() as d:
            run_sweep_cli(8, Path(d) / "warm")
            part_d(Path(d), args.only_first)
        print(f"machine: {CORES} cores; load average now {os.getloadavg()[0]:.2f} (other work inflates every figure)")
        return
    if args.only_g:
        with tempfile.TemporaryDirectory() as d:
            c5, _ = c_dp5(Path(d))
        part_g()
        print(f"machine: C DP5 {c5 * 1e3:.2f} ms per run now (0.97 ms on a quiet machine); load average "
              f"{os.getloadavg()[0]:.2f}")
        return
    from eatrun.scenario.warmup import warm_up

    C, _, spec, y0, loop = kernel_case()
    warm_up()
    with tempfile.TemporaryDirectory() as d:
        work = Path(d)
        c_per_run = part_a(C, spec, y0, loop, work)
        from eatrun.engine.compiled import perloop

        for scheme in C.SCHEMES:
            if scheme != "dp5":
                part_b_kernel(C, spec, y0, c_per_run, scheme)
                continue
            for flag, label in (("0", " (shared integrator)"), ("1", " (per-loop integrator)")):
                os.environ[perloop.ENV] = flag  # run_batch takes the per-loop one once cached (part a)
                part_b_kernel(C, spec, y0, c_per_run, scheme, label)
        os.environ.pop(perloop.ENV)

        run_sweep_cli(8, work / "warm")  # make sure the numba cache is warm for the subprocesses
        before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        big, shared_big = [], []  # two runs each, alternating (A/B): one can be unlucky
        for k in range(2):
            shared_big.append(run_sweep_cli(N_BIG, work / f"big-shared{k}", env={perloop.ENV: "0"}))
            big.append(run_sweep_cli(N_BIG, work / f"big{k}"))
        peak_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        wall_s, _, _, man_s = min(shared_big, key=lambda b: b[0])
        print(f"    eatrun sweep --monte-carlo {N_BIG} with {perloop.ENV}=0 (the shared integrator): {wall_s:.1f} s wall "
              f"(best of 2, the other {max(b[0] for b in shared_big):.1f} s), integrate "
              f"{man_s['timings_s']['tasks']:.1f} s")
        wall, _, _, man = min(big, key=lambda b: b[0])
        t = man["timings_s"]
        per_core = t["tasks"] * CORES / N_BIG
        print(f"    eatrun sweep --monte-carlo {N_BIG} (dp5 on the per-loop integrator, one method, metrics only, files and "
              f"figures): {wall:.1f} s wall "
              f"(best of 2, the other {max(b[0] for b in big):.1f} s; goal < 15 s) "
              f"(validate {t['validate']:.1f} s, build {t['build']:.1f} s, integrate {t['tasks']:.1f} s, "
              f"write {t['write']:.1f} s, start-up and imports {wall - man['wall_time_s']:.1f} s); "
              f"integration {per_core * 1e3:.2f} ms per run per core = {per_core / c_per_run:.2f}x C; the whole command "
              f"{wall * CORES / N_BIG * 1e3:.2f} ms per run per core = {wall * CORES / N_BIG / c_per_run:.2f}x C RK4 "
              f"(goal <= 1.2x); "
              f"CPU time of the sweep process {t['cpu_this_process']:.1f} s")
        if args.only_ab:
            print(f"machine: {CORES} cores; load average now {os.getloadavg()[0]:.2f}")
            return
        print(f"(c) peak memory of that sweep process: {peak_kib / 1024:.0f} MiB (ru_maxrss"
              + (", the largest child so far" if before else "") + "); goal < 2048 MiB")
        part_d(work, 2)
        part_e(work, man_s["timings_s"]["tasks"] * CORES / N_BIG)  # shared integrator on both sides
        part_f(work)
    part_g()
    print(f"machine: {CORES} cores; load average now {os.getloadavg()[0]:.2f} (other work inflates every figure)")


PERTURBED = [
    ("unicycle_circle", ROOT / "scenarios" / "unicycle_circle.yaml", (),
     ("initial.error.x=uniform(-1,1)", "initial.error.y=uniform(-0.5,0.5)")),
    ("pvtol_delayed + gusts and random wind", SCENARIO,
     ("--set", "perturbations.wind={force: [0.3, 0], gust_amplitude: [0.5, 0.2], random_std: [0.3, 0.3]}"),
     ("initial.error.x=uniform(-2,2)", "initial.error.y=uniform(-0.5,0.5)")),
    ("pvtol_delayed + actuator_lag", SCENARIO, ("--set", "perturbations.actuator_lag={u2: 0.05, T_d: 0.02}"),
     ("initial.error.x=uniform(-2,2)", "initial.error.y=uniform(-0.5,0.5)")),
    ("pvtol_delayed + delay", SCENARIO, ("--set", "perturbations.delay={u2: 0.02}"),
     ("initial.error.x=uniform(-2,2)", "initial.error.y=uniform(-0.5,0.5)")),
]
N_PERTURBED = int(os.environ.get("BENCH_PERTURBED_RUNS", "10000"))
N_SCIPY = int(os.environ.get("BENCH_SCIPY_RUNS", "1000"))


def part_e(work: Path, table1_per_core: float) -> None:
    """(e) 10,000-run sweeps of perturbed loops, per simulated second against a Table 1 sweep of as
    many runs made just before each (and against the one of (b)), all on the shared integrator (``EATRUN_PERLOOP=0``): like for like whatever numba's cache
    holds, and no per-loop compile started in the background to slow the parts that follow."""
    from eatrun.engine.compiled import perloop
    from eatrun.scenario.load import load_scenario

    shared = {perloop.ENV: "0"}

    t1 = table1_per_core / 7.5
    for name, scen, extra, draws in PERTURBED:
        sets = [extra[i + 1] for i in range(0, len(extra), 2)]
        s = load_scenario(scen, sets).scenario
        import shutil

        _, _, _, warm = run_sweep_cli(8, work / "e-warm", scenario=scen, extra=extra, draws=draws,  # compiles once
                                      env=shared)
        shutil.rmtree(work / "e-warm", ignore_errors=True)
        # scipy runs: fewer, the cost per run is what matters
        n = N_PERTURBED if str(warm.get("engine", "")).startswith("compiled") else N_SCIPY
        # the Table 1 sweep again just before, so that the ratio compares runs of the same minute
        # (outside load on this machine changes by 2x within a benchmark run)
        _, _, _, ref = run_sweep_cli(N_PERTURBED, work / "e-ref", env=shared)
        shutil.rmtree(work / "e-ref", ignore_errors=True)
        t1_here = ref["timings_s"]["tasks"] * CORES / N_PERTURBED / 7.5
        wall, _, _, man = run_sweep_cli(n, work / "e-big", scenario=scen, extra=extra, draws=draws, env=shared)
        engine = man.get("engine", "?")
        shutil.rmtree(work / "e-big", ignore_errors=True)
        per_core = man["timings_s"]["tasks"] * CORES / n
        per_sim_s = per_core / s.simulation.duration
        print(f"(e) {name}: {n} runs of {s.simulation.duration:g} s, {wall:.1f} s wall, engine {engine}: "
              f"{per_core * 1e3:.2f} ms per run per core = {per_sim_s * 1e3:.3f} ms per simulated second = "
              f"{per_sim_s / t1_here:.2f}x the Table 1 sweep run just before it (goal <= 3x; {per_sim_s / t1:.2f}x "
              f"the one of (b); both on the shared integrator)")


def part_f(work: Path) -> None:
    """(f) first use on a fresh machine: empty kernel and numba caches."""
    fresh = work / "fresh-cache"
    env = {"EATRUN_KERNEL_CACHE": str(fresh / "kernels"), "NUMBA_CACHE_DIR": str(fresh / "numba")}
    wall, _, _, man = run_sweep_cli(N_FIRST, work / "fresh", env=env)
    print(f"(f) eatrun sweep of {N_FIRST} Table 1 runs with empty caches (every compile included): {wall:.1f} s wall "
          f"(goal < 15 s); the same with warm caches: see (d)")


def part_g() -> None:
    """(g) ``eatrun simulate scenarios/pvtol_delayed.yaml`` as a whole process (median of 7), with
    the bytecode of eatrun's modules cached as an installed package has it: in a temporary
    ``PYTHONPYCACHEPREFIX`` (warmed by a first run), whatever ``PYTHONDONTWRITEBYTECODE`` says (with
    it set and an editable install, every process compiles eatrun's sources again, about 0.17 s)."""
    walls = []
    with tempfile.TemporaryDirectory() as d:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env["PYTHONPYCACHEPREFIX"] = f"{d}/pyc"
        for k in range(8):
            t0 = time.perf_counter()
            subprocess.run([EATRUN, "simulate", str(SCENARIO), "--out", f"{d}/s{k}"], check=True, env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            if k:  # the first run writes the bytecode
                walls.append(time.perf_counter() - t0)
    print(f"(g) eatrun simulate scenarios/pvtol_delayed.yaml, whole process: median {sorted(walls)[3]:.2f} s of 7 "
          f"(min {min(walls):.2f} s; goal: no slower than 0.67 s; it runs on the scipy engine and never waits for a "
          f"compile)")


if __name__ == "__main__":
    sys.exit(main())
