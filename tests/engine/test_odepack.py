"""eatrun.engine.odepack: scipy's LSODA called without scipy.integrate's package import."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.integrate

from eatrun.engine import odepack


def _van_der_pol(t: float, y: np.ndarray, mu: float) -> list[float]:
    return [y[1], mu * (1.0 - y[0] ** 2) * y[1] - y[0]]


def test_direct_call_is_used() -> None:
    """With the installed scipy the direct call passes its check (if this fails, scipy changed
    its private call and every simulate pays the 0.5 s package import again)."""
    assert odepack._solver() is not odepack._public


@pytest.mark.parametrize("mu, mxstep, hmax", [(1.0, 50_000, 0.0), (30.0, 50_000, 0.05), (30.0, 80, 0.0)])
def test_bit_for_bit_scipy_odeint(mu: float, mxstep: int, hmax: float) -> None:
    """Same solution, counters and message as scipy.integrate.odeint, success and failure (at
    mxstep = 80 LSODA gives up at the relaxation jump near t = 50 s)."""
    t = np.linspace(0.0, 60.0, 601)
    y0 = np.array([2.0, 0.0])
    sol, info = odepack.odeint(_van_der_pol, y0, t, (mu,), rtol=1e-8, atol=1e-10, hmax=hmax, mxstep=mxstep)
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref, ref_info = scipy.integrate.odeint(_van_der_pol, y0, t, args=(mu,), tfirst=True, rtol=1e-8,
                                                   atol=1e-10, full_output=True, hmax=hmax, mxstep=mxstep)
    assert info["message"] == ref_info["message"]
    # After a failure, the counters' entries past the last interval reached are not written.
    reached = int(np.argmin(ref_info["tcur"] >= t[1:] - 1e-12)) if mxstep <= 80 else len(t) - 1
    assert 0 < reached < len(t) - 1 or mxstep > 80
    np.testing.assert_array_equal(sol[:reached + 1], ref[:reached + 1])
    for key in ("nst", "nfe", "tcur", "hu"):
        np.testing.assert_array_equal(info[key][:reached], ref_info[key][:reached])
    assert info["message"].startswith("Integration successful") == (mxstep > 80)


def test_closed_form() -> None:
    """y' = -2 y from 1: e^(-2t) at the output times, to LSODA's tolerance."""
    t = np.linspace(0.0, 3.0, 31)
    sol, info = odepack.odeint(lambda t, y: -2.0 * y, np.array([1.0]), t, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sol[:, 0], np.exp(-2.0 * t), rtol=1e-8, atol=1e-12)
    assert info["message"] == odepack.MESSAGES[2] and math.isfinite(float(info["tcur"][-1]))


def test_simulate_does_not_import_scipy_integrate() -> None:
    """A scipy-engine run loads the LSODA extension only, not scipy.integrate's package."""
    code = ("import sys; from eatrun.api import load_scenario, simulate; "
            "r = simulate(load_scenario('scenarios/pvtol_delayed.yaml')); "
            "assert r.status == 'completed', r.status; "
            "print('scipy.integrate' in sys.modules, 'scipy.integrate._odepack' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=__file__.rsplit("/tests/", 1)[0])
    assert out.stdout.split() == ["False", "True"]


@pytest.mark.parametrize("broken", ["missing", "raises", "wrong"])
def test_falls_back_to_the_public_odeint(monkeypatch: pytest.MonkeyPatch, broken: str) -> None:
    """An extension that is missing, whose call fails, or that fails the closed-form check is
    replaced by scipy.integrate.odeint, with the same numbers."""
    class Wrong:
        @staticmethod
        def odeint(*args: object) -> tuple[np.ndarray, dict[str, object], int]:
            return np.zeros((2, 1)), {"nst": [], "nfe": [], "tcur": []}, 2

    def raises(*args: object) -> object:
        raise TypeError("odeint() takes 20 arguments")

    load = {"missing": lambda: None, "raises": lambda: type("X", (), {"odeint": staticmethod(raises)}),
            "wrong": lambda: Wrong}[broken]
    monkeypatch.setattr(odepack, "_load_extension", load)
    odepack._solver.cache_clear()
    try:
        assert odepack._solver() is odepack._public
        t = np.linspace(0.0, 1.0, 11)
        sol, info = odepack.odeint(lambda t, y: -y, np.array([1.0]), t, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(sol[:, 0], np.exp(-t), rtol=1e-8)
        assert info["message"] == odepack.MESSAGES[2]
    finally:
        odepack._solver.cache_clear()
