"""The paper's claims C1-C13 (NOTES.md section 5) as functions from run data to verdicts.

Each claim states its rule in plain words; thresholds were fixed from the paper's wording
before any result was looked at, and are never tuned to turn a verdict. A verdict is
``reproduced``, ``deviates`` or ``not applicable yet`` (the part of eatrun it needs is not
built). Inputs are :class:`eatrun.io.rundata.RunData` (columns, metrics, scenario) keyed by method.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from eatrun.model.plants.pvtol import lyapunov_P
from eatrun.model.tracking import method_label as L

REPRODUCED, DEVIATES, NA = "reproduced", "deviates", "not applicable yet"


@dataclass
class Verdict:
    claim: str
    statement: str
    rule: str
    variant: str
    verdict: str
    evidence: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {"claim": self.claim, "variant": self.variant, "verdict": self.verdict, "evidence": self.evidence}


def _ok(flags: list[bool]) -> str:
    return REPRODUCED if all(flags) else DEVIATES


def _conv(m: dict[str, Any]) -> float:
    c = m.get("convergence_time")
    return float("inf") if c is None else float(c)


VIEW_NOTE = "not judged: "
"""Prefix of the evidence lines that show the path and schedule errors (issue 15): the two other
views of a comparison, shown beside the claims' own evidence; no verdict rule reads them."""


def _views(runs: dict[str, Any]) -> str:
    """Path error, schedule error and max |r - t| of each run, as one evidence line."""
    def line(key: str) -> str:
        return ", ".join(f"{L(m)} {_num(r.metrics.get(key), '.4g')}" for m, r in runs.items())

    return (f"{VIEW_NOTE}path IAE {line('path_iae')} m s; schedule IAE {line('schedule_iae')} m s; "
            f"max |r - t| {line('max_abs_r_minus_t')} s")


def _window(run: Any, name: str, t0: float, t1: float) -> np.ndarray:
    t = run.columns["t"]
    return run.columns[name][(t >= t0) & (t <= t1)]


def _at(run: Any, name: str, t: float) -> float:
    ts = run.columns["t"]
    return float(run.columns[name][int(np.argmin(np.abs(ts - t)))])


def _td_clipped(run: Any) -> float:
    """Seconds with T_d outside its saturation band (the run's metric, computed once in metrics.py)."""
    return float(run.metrics["saturation_time_by_signal"].get("T_d", 0.0))


def _any_clipped(run: Any, t0: float, t1: float) -> float:
    t = run.columns["t"]
    mask = (run.columns["T_d"] != run.columns["T_d_applied"]) | (run.columns["u2"] != run.columns["u2_applied"])
    mask &= (t >= t0) & (t <= t1)
    return float(np.count_nonzero(mask) * float(t[1] - t[0]))


# --- one-state system ------------------------------------------------------------------------

C1_TEXT = ("Fig. 3: TT error decays as exp(-K_p t), NDEAT as exp(-(K_p+K_r) t); r' starts low for EAT; "
           "SDEAT then exceeds 1 and r approaches t; final r of NDEAT < that of TT.")
C1_RULE = ("max relative deviation from the closed forms < 1e-3; sigma(0) < 1 for NDEAT and SDEAT; "
           "max sigma of SDEAT > 1 and |r - t| at the end of SDEAT < 0.1 x that of NDEAT; final r NDEAT < TT.")


def claim_c1(runs: dict[str, Any], variant: str, k_p: float = 0.5, k_r: float = 0.5) -> Verdict:
    ev, flags = [], []
    for m, rate in (("tt", k_p), ("ndeat", k_p + k_r)):
        c = runs[m].columns
        e0 = c["e_x"][0]
        exact = e0 * np.exp(-rate * c["t"])
        dev = float(np.max(np.abs(c["e_x"] - exact) / np.abs(exact)))
        ev.append(f"{L(m)}: max relative deviation from e0 exp(-{rate:g} t) = {dev:.2e}")
        flags.append(dev < 1e-3)
    for m in ("ndeat", "sdeat"):
        s0 = float(runs[m].columns["sigma"][0])
        ev.append(f"{L(m)}: sigma(0) = {s0:.3f}")
        flags.append(s0 < 1)
    sd, nd, tt = runs["sdeat"].metrics, runs["ndeat"].metrics, runs["tt"].metrics
    ev.append(f"SDEAT: max sigma = {sd['sigma_max']:.4f}; final r - t: SDEAT {sd['final_r_minus_t']:.4f} s, "
              f"NDEAT {nd['final_r_minus_t']:.4f} s")
    flags.append(sd["sigma_max"] > 1 and abs(sd["final_r_minus_t"]) < 0.1 * abs(nd["final_r_minus_t"]))
    ev.append(f"final r: NDEAT {nd['final_r']:.4f}, TT {tt['final_r']:.4f}")
    flags.append(nd["final_r"] < tt["final_r"])
    return Verdict("C1", C1_TEXT, C1_RULE, variant, _ok(flags), ev)


C2_TEXT = ("Steady errors under delta: TT delta u_des/((1+delta) K_p), NDEAT delta u_des/((1+delta) K_p + K_r); "
           "NDEAT's about half of TT's for K_p = K_r = 0.5.")
C2_RULE = "final errors within 1e-3 m of the closed forms for every delta; NDEAT/TT ratio at delta = 0.2 in [0.4, 0.6]."


def claim_c2(by_delta: dict[float, dict[str, Any]], k_p: float = 0.5, k_r: float = 0.5) -> Verdict:
    ev, flags = [], []
    for d, runs in sorted(by_delta.items()):
        e_tt = float(runs["tt"].columns["e_x"][-1])
        e_nd = float(runs["ndeat"].columns["e_x"][-1])
        f_tt = d / ((1 + d) * k_p)
        f_nd = d / ((1 + d) * k_p + k_r)
        ev.append(f"delta {d:+.2f}: TT {e_tt:.5f} (closed form {f_tt:.5f}), NDEAT {e_nd:.5f} ({f_nd:.5f}) m")
        flags.append(abs(e_tt - f_tt) < 1e-3 and abs(e_nd - f_nd) < 1e-3)
        if abs(d - 0.2) < 1e-12:
            ratio = e_nd / e_tt
            ev.append(f"delta 0.2: NDEAT / TT = {ratio:.3f}")
            flags.append(0.4 <= ratio <= 0.6)
    return Verdict("C2", C2_TEXT, C2_RULE, "integrator_delta", _ok(flags), ev)


P_PRINTED = np.array([[436.3905, 281.1773, 53.4184, 0.0001], [281.1773, 189.7791, 39.2207, 0.1210],
                      [53.4184, 39.2207, 10.4683, 0.0780], [0.0001, 0.1210, 0.0780, 0.0148]])


def claim_c3(K_o: tuple[float, ...] = (-3604.0, -2328.0, -509.25, -39.0)) -> Verdict:
    P = lyapunov_P(K_o)
    dev = float(np.max(np.abs(P - P_PRINTED)))
    return Verdict("C3", "P_o as printed.", "max |P_o - printed| <= 5e-5 (four printed decimals)", "-",
                   REPRODUCED if dev <= 5e-5 + 1e-12 else DEVIATES, [f"max |P_o - printed| = {dev:.2e}"])


# --- PVTOL Table 1 ---------------------------------------------------------------------------

C4_TEXT = ("Figs 4-6: NDEAT converges fastest in every Table 1 case; V falls much faster for EAT than for TT, "
           "above all when the robot is delayed.")
C4_RULE = ("NDEAT has the strictly smallest convergence_time (error < 0.05 m for good) in each case; in each case "
           "time_to_1pct_V of NDEAT and SDEAT <= 0.5 x TT's; the TT/EAT ratio of time_to_1pct_V is largest "
           "in the delayed case.")


def _t1pct(m: dict[str, Any]) -> float:
    v = m.get("time_to_1pct_V")
    return float("inf") if v is None else float(v)


def claim_c4(cases: dict[str, dict[str, Any]], variant: str) -> Verdict:
    ev, flags, ratios = [], [], {}
    for case, runs in cases.items():
        conv = {m: _conv(r.metrics) for m, r in runs.items()}
        strict = all(conv["ndeat"] < v for m, v in conv.items() if m != "ndeat")
        ev.append(f"{case}: convergence_time " + ", ".join(f"{L(m)} {v:.3f}" for m, v in conv.items()) + " s")
        flags.append(strict)
        v1 = {m: _t1pct(r.metrics) for m, r in runs.items()}
        ev.append(f"{case}: time_to_1pct_V " + ", ".join(f"{L(m)} {v:.3f}" for m, v in v1.items()) + " s")
        flags.append(v1["ndeat"] <= 0.5 * v1["tt"] and v1["sdeat"] <= 0.5 * v1["tt"])
        ratios[case] = v1["tt"] / max(v1["ndeat"], v1["sdeat"])
        ev.append(f"{case}: " + _views(runs))
    if "delayed" in ratios:
        ev.append("TT / slower-EAT time_to_1pct_V ratio: " + ", ".join(f"{c} {r:.2f}" for c, r in ratios.items()))
        flags.append(ratios["delayed"] == max(ratios.values()))
    return Verdict("C4", C4_TEXT, C4_RULE, variant, _ok(flags), ev)


C5_TEXT = "TT enters the saturation zone (T_d > 16 N) often and for long periods; EAT barely does."
C5_RULE = ("TT has T_d outside [0, 16] N for >= 0.5 s in at least two of the three cases; NDEAT and SDEAT for "
           "<= 0.2 s (under 3 % of the 7.5 s run) in every case.")


def claim_c5(cases: dict[str, dict[str, Any]], variant: str) -> Verdict:
    ev, tt_long, eat_ok = [], 0, []
    for case, runs in cases.items():
        s = {m: _td_clipped(r) for m, r in runs.items()}
        ev.append(f"{case}: T_d saturated " + ", ".join(f"{L(m)} {v:.3f}" for m, v in s.items()) + " s")
        tt_long += s["tt"] >= 0.5
        eat_ok.append(s["ndeat"] <= 0.2 and s["sdeat"] <= 0.2)
    return Verdict("C5", C5_TEXT, C5_RULE, variant, _ok([tt_long >= 2, *eat_ok]), ev)


C6_TEXT = "Under TT, Y can fall low (below -0.5 m is impossible for the real PVTOL: a ground collision)."
C6_RULE = "TT's min y < -0.5 m in at least one Table 1 case; NDEAT and SDEAT stay above -0.5 m in all."


def claim_c6(cases: dict[str, dict[str, Any]], variant: str) -> Verdict:
    ev, tt_low, eat = [], False, []
    for case, runs in cases.items():
        y = {m: r.metrics["min_y"] for m, r in runs.items()}
        ev.append(f"{case}: min y " + ", ".join(f"{L(m)} {v:.3f}" for m, v in y.items()) + " m")
        tt_low |= y["tt"] < -0.5
        eat.append(y["ndeat"] >= -0.5 and y["sdeat"] >= -0.5)
    return Verdict("C6", C6_TEXT, C6_RULE, variant, _ok([tt_low, *eat]), ev)


C7_TEXT = ("sigma is far from 1 early; later about 1 for NDEAT and above 1 for SDEAT; by about 7 s SDEAT has r "
           "close to t while NDEAT keeps a gap.")
C7_RULE = ("in each case: max |sigma - 1| over the first second >= 0.5 for NDEAT and SDEAT; over t in [3, 7.5] s "
           "NDEAT's |sigma - 1| <= 0.05 and SDEAT's mean sigma > 1; at t = 7 s |r - t| of SDEAT <= 0.25 x NDEAT's.")


def claim_c7(cases: dict[str, dict[str, Any]], variant: str) -> Verdict:
    ev, flags = [], []
    for case, runs in cases.items():
        nd, sd = runs["ndeat"], runs["sdeat"]
        early = {m: float(np.max(np.abs(_window(r, "sigma", 0, 1) - 1))) for m, r in (("ndeat", nd), ("sdeat", sd))}
        late_nd = float(np.max(np.abs(_window(nd, "sigma", 3, 7.5) - 1)))
        late_sd = float(np.mean(_window(sd, "sigma", 3, 7.5)))
        gap = {m: abs(_at(r, "r", 7.0) - 7.0) for m, r in (("ndeat", nd), ("sdeat", sd))}
        ev.append(f"{case}: early max|sigma-1| NDEAT {early['ndeat']:.3f}, SDEAT {early['sdeat']:.3f}; "
                  f"late NDEAT max|sigma-1| {late_nd:.4f}, SDEAT mean sigma {late_sd:.4f}; "
                  f"|r-t| at 7 s NDEAT {gap['ndeat']:.4f}, SDEAT {gap['sdeat']:.4f} s")
        flags += [min(early.values()) >= 0.5, late_nd <= 0.05, late_sd > 1, gap["sdeat"] <= 0.25 * gap["ndeat"]]
    return Verdict("C7", C7_TEXT, C7_RULE, variant, _ok(flags), ev)


C8_TEXT = "Ahead case: all methods behave satisfactorily; TT is the only one that saturates at first."
C8_RULE = ("ahead case: every method converges (convergence_time not null) with min y >= -0.5 m; in the first "
           "second TT clips T_d or u2 for > 0 s, NDEAT and SDEAT for 0 s.")


def claim_c8(runs: dict[str, Any], variant: str) -> Verdict:
    ev, flags = [], []
    for m, r in runs.items():
        ev.append(f"{L(m)}: convergence_time {r.metrics['convergence_time']}, min y {r.metrics['min_y']:.3f} m, "
                  f"clipped in first 1 s: {_any_clipped(r, 0, 1):.3f} s")
        flags.append(r.metrics["convergence_time"] is not None and r.metrics["min_y"] >= -0.5)
    flags.append(_any_clipped(runs["tt"], 0, 1) > 0)
    flags.append(_any_clipped(runs["ndeat"], 0, 1) == 0 and _any_clipped(runs["sdeat"], 0, 1) == 0)
    return Verdict("C8", C8_TEXT, C8_RULE, variant, _ok(flags), ev)


C9_TEXT = "Neither case: TT keeps X close but Y falls considerably."
C9_RULE = "neither case, TT: max |e_x| < 0.25 m and min y < -0.5 m (the paper's own ground-collision level)."


def claim_c9(runs: dict[str, Any], variant: str) -> Verdict:
    tt = runs["tt"]
    ex = float(np.max(np.abs(tt.columns["e_x"])))
    ymin = tt.metrics["min_y"]
    return Verdict("C9", C9_TEXT, C9_RULE, variant, _ok([ex < 0.25, ymin < -0.5]),
                   [f"TT: max |e_x| = {ex:.3f} m, min y = {ymin:.3f} m"])


C10_TEXT = "Fig. 7, delayed case: during transients NDEAT demands less input than SDEAT, and SDEAT much less than TT."
C10_RULE = ("delayed case, RMS of each demanded input over the transient t in [0.1, 3] s: NDEAT < SDEAT and "
            "TT >= 2 x SDEAT, for u1 and for u2.")


def claim_c10(runs: dict[str, Any], variant: str) -> Verdict:
    ev, flags = [], []
    for u in ("u1", "u2"):
        rms = {m: float(np.sqrt(np.mean(_window(r, u, 0.1, 3.0) ** 2))) for m, r in runs.items()}
        ev.append(f"RMS {u}: " + ", ".join(f"{L(m)} {v:.3f}" for m, v in rms.items()))
        flags += [rms["ndeat"] < rms["sdeat"], rms["tt"] >= 2 * rms["sdeat"]]
    ev.append(_views(runs))
    return Verdict("C10", C10_TEXT, C10_RULE, variant, _ok(flags), ev)


C11_TEXT = ("Fig. 8, equidistant path: EAT has no tracking problem; NDEAT converges slightly better than SDEAT, "
            "SDEAT better than TT; the projection-based path follower is undefined there.")
C11_RULE = ("NDEAT and SDEAT converge (convergence_time not null); IAE NDEAT < SDEAT < TT; the PF run "
            "(tracking.method=pf, r minimising the controller's V) ends with status projection_undefined.")


def claim_c11(runs: dict[str, Any], variant: str) -> Verdict:
    eat = {m: r for m, r in runs.items() if m != "pf"}
    iae = {m: r.metrics["iae"] for m, r in eat.items()}
    conv = {m: r.metrics["convergence_time"] for m, r in eat.items()}
    ev = ["IAE " + ", ".join(f"{L(m)} {v:.4f}" for m, v in iae.items()) + " m s",
          "convergence_time " + ", ".join(f"{L(m)} {v}" for m, v in conv.items()) + " s"]
    flags = [conv["ndeat"] is not None, conv["sdeat"] is not None, iae["ndeat"] < iae["sdeat"] < iae["tt"]]
    ev.append(_views(runs))
    pf = runs.get("pf")
    if pf is None:
        ev.append("PF: not run")
        flags.append(False)
    else:
        ev.append(f"PF: status {pf.metrics['status']} at t = {pf.metrics.get('t_event')} s ({pf.metrics['message']})")
        flags.append(pf.metrics["status"] == "projection_undefined")
    return Verdict("C11", C11_TEXT, C11_RULE, variant, _ok(flags), ev)


C12_TEXT = ("EAT is more robust than TT against input saturation, path curvature discontinuities and a scale "
            "between demanded and real inputs.")
C12_RULE = ("sweeps of the Table 1 delayed case over delta in [-0.3, 0.3] (7 points), the T_d limit (12, 14, 16, 20, "
            "30 N) and a first-order lag on u2 (0.01, 0.03, 0.05, 0.1 s), and of a rectangle with sharp corners "
            "(pvtol_corner, speed 0.5, 1.0, 1.5 m/s): in every family, NDEAT and SDEAT each have a success rate "
            "(completed and converged, convergence_time not null) >= TT's and a median IAE <= TT's.")


def claim_c12(families: dict[str, list[dict[str, Any]]]) -> Verdict:
    """C12 from sweep rows (``method``, ``status``, ``convergence_time``, ``iae``; shown, not judged:
    ``path_iae``, ``schedule_iae``, ``settled``) per family."""
    import math
    import statistics

    ev, flags = [], []
    for fam, rows in families.items():
        stats = {}
        for m in ("tt", "ndeat", "sdeat"):
            mine = [r for r in rows if r["method"] == m]
            ok = [r for r in mine if r["status"] == "completed" and r["convergence_time"] is not None
                  and not (isinstance(r["convergence_time"], float) and math.isnan(r["convergence_time"]))]
            iae = [float(r["iae"]) for r in mine if r["iae"] is not None and math.isfinite(float(r["iae"]))]
            stats[m] = (len(ok) / len(mine) if mine else 0.0, statistics.median(iae) if iae else math.inf,
                        len(mine))
        ev.append(f"{fam}: " + ", ".join(f"{L(m)} success {k[0]:.0%} of {k[2]}, median IAE {k[1]:.4g} m s"
                                         for m, k in stats.items()))
        ev.append(f"{fam}: {VIEW_NOTE}" + "; ".join(
            f"{L(m)} median path IAE {_median(rows, m, 'path_iae')}, median schedule IAE "
            f"{_median(rows, m, 'schedule_iae')} m s, settled {_share(rows, m, 'settled')}" for m in stats))
        for m in ("ndeat", "sdeat"):
            flags.append(stats[m][0] >= stats["tt"][0] and stats[m][1] <= stats["tt"][1])
    return Verdict("C12", C12_TEXT, C12_RULE, "sweeps", _ok(flags) if families else NA, ev)


def _median(rows: list[dict[str, Any]], method: str, key: str) -> str:
    """The median of ``key`` over the finite values of ``method``'s rows, as text ("-": none)."""
    import math
    import statistics

    vals = [float(r[key]) for r in rows if r["method"] == method and r.get(key) is not None
            and math.isfinite(float(r[key]))]
    return format(statistics.median(vals), ".4g") if vals else "-"


def _share(rows: list[dict[str, Any]], method: str, key: str) -> str:
    """The share of ``method``'s rows whose ``key`` is true, as a percentage ("-": no rows)."""
    mine = [r for r in rows if r["method"] == method]
    return f"{sum(1 for r in mine if r.get(key) is True) / len(mine):.0%}" if mine else "-"


def claims_not_built() -> list[Verdict]:
    """Claims whose experiments were not run (the ``c12`` group not selected)."""
    return [Verdict("C12", C12_TEXT, C12_RULE, "sweeps", NA, ["the c12 sweeps were not run (reproduce --only c12)"])]


# --- unicycle -------------------------------------------------------------------------------

C13_TEXT = ("Unicycle: with the printed e_sigma the same TT controller stays convergent under NDEAT and "
            "converges at least as fast as under TT.")
C13_RULE = ("on each shipped unicycle scenario: NDEAT completes and converges (convergence_time not null: the "
            "position-error norm below metrics.tolerance for good); convergence_time of NDEAT <= TT's; "
            "time_to_1pct_V of NDEAT <= TT's (V falls at least as fast, Remark 1). SDEAT is shown, not judged "
            "(C13 is stated for NDEAT).")


def _num(v: Any, fmt: str) -> str:
    return "-" if v is None else format(float(v), fmt)


def claim_c13(runs: dict[str, Any], variant: str) -> Verdict:
    """C13 on one unicycle scenario: ``runs`` has at least ``tt`` and ``ndeat`` (``sdeat`` optional)."""
    ev, flags = [], []
    conv = {m: _conv(r.metrics) for m, r in runs.items()}
    v1 = {m: _t1pct(r.metrics) for m, r in runs.items()}
    ev.append("status " + ", ".join(f"{L(m)} {r.metrics['status']}" for m, r in runs.items()))
    ev.append("convergence_time " + ", ".join(f"{L(m)} {v:.3f}" for m, v in conv.items()) + " s")
    ev.append("time_to_1pct_V " + ", ".join(f"{L(m)} {v:.3f}" for m, v in v1.items()) + " s")
    ev.append("IAE " + ", ".join(f"{L(m)} {_num(r.metrics.get('iae'), '.4f')}" for m, r in runs.items()) + " m s")
    nd = runs["ndeat"].metrics
    flags.append(nd["status"] == "completed" and nd.get("convergence_time") is not None)
    flags.append(conv["ndeat"] <= conv["tt"])
    flags.append(v1["ndeat"] <= v1["tt"])
    return Verdict("C13", C13_TEXT, C13_RULE, variant, _ok(flags), ev)
