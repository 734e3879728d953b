"""One-state system: the closed forms of NOTES section 2 (claims C1 and C2)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import INTEGRATOR, simulate

K_P = 0.5
K_R = 0.5
E0 = -1.5
# e = x - x_des(r) is a difference of two O(10 m) states; relative accuracy 1e-6 on an error that
# decays to 1e-4 m needs the solver's tolerance well below the default 1e-8.
TIGHT = ("simulation.rtol=1e-12", "simulation.atol=1e-13")


@pytest.mark.parametrize("form", ["section1", "lyapunov"])
def test_tt_error_decays_as_exp_minus_kp_t(form: str) -> None:
    res = simulate(INTEGRATOR, "tracking.method=tt", f"tracking.form={form}", *TIGHT)
    e = res.y[0] - res.y[1]
    exact = E0 * np.exp(-K_P * res.t)
    assert np.max(np.abs(e - exact) / np.abs(exact)) < 1e-6
    assert np.max(np.abs(res.y[1] - res.t)) < 1e-12  # TT: r = t (to rounding)


@pytest.mark.parametrize("form", ["section1", "lyapunov"])
def test_ndeat_error_decays_as_exp_minus_kp_plus_kr_t(form: str) -> None:
    # With u_des = 1 m/s, the Section 1 law K_r e / u_des and the Lyapunov law k_sigma e u_des coincide.
    res = simulate(INTEGRATOR, "tracking.method=ndeat", f"tracking.form={form}", *TIGHT)
    e = res.y[0] - (res.y[1] * 1.0)  # x_des(r) = r
    exact = E0 * np.exp(-(K_P + K_R) * res.t)
    assert np.max(np.abs(e - exact) / np.abs(exact)) < 1e-6
    # the reference waits: r' starts at 1 + K_r e0 = 0.25 and r ends below t
    assert res.signals.sigma[0] == pytest.approx(1 + K_R * E0)
    assert res.y[1, -1] == pytest.approx(10 + K_R * E0 / (K_P + K_R) * (1 - np.exp(-10)), abs=1e-6)


def test_section1_sdeat_error_e_rt_decays_as_exp_minus_kp_plus_krt_t() -> None:
    res = simulate(INTEGRATOR, "tracking.method=sdeat", "tracking.form=section1", *TIGHT)
    e_rt = res.y[0] - res.y[1] + 2.0 * (res.t - res.y[1])
    exact = E0 * np.exp(-(K_P + K_R) * res.t)
    assert np.max(np.abs(e_rt - exact) / np.abs(exact)) < 1e-6


@pytest.mark.parametrize("delta", [-0.3, 0.2, 0.5])
def test_steady_errors_under_delta(delta: float) -> None:
    tt = simulate(INTEGRATOR, "tracking.method=tt", f"perturbations.delta={delta}", "simulation.duration=40",
                  "simulation.output_dt=0.01")
    nd = simulate(INTEGRATOR, "tracking.method=ndeat", "tracking.form=section1", f"perturbations.delta={delta}",
                  "simulation.duration=40", "simulation.output_dt=0.01")
    e_tt = tt.y[0, -1] - tt.y[1, -1]
    e_nd = nd.y[0, -1] - nd.y[1, -1]
    assert e_tt == pytest.approx(delta / ((1 + delta) * K_P), abs=1e-4)
    assert e_nd == pytest.approx(delta / ((1 + delta) * K_P + K_R), abs=1e-4)


def test_ndeat_roughly_halves_the_steady_error_for_kp_equal_kr() -> None:
    ratio = (0.2 / (1.2 * K_P + K_R)) / (0.2 / (1.2 * K_P))
    assert 0.5 < ratio < 0.6  # "divided by almost 50 %"
