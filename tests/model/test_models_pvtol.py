"""PVTOL model and controller: the printed P_o, the flat map and its inverse, the input map."""

from __future__ import annotations

import numpy as np
import pytest

from eatrun.model.plants.pvtol import (
    FlatLinearConfig,
    FlatLinearController,
    PVTOLConfig,
    PVTOLPlant,
    closed_loop_matrix,
    drift_and_decoupling,
    flat_to_state,
    inputs_from_flat_input,
    lyapunov_P,
    state_to_flat,
)
from eatrun.util.xp import ARRAY, SCALAR

K_O = (-3604.0, -2328.0, -509.25, -39.0)
P_PRINTED = np.array([
    [436.3905, 281.1773, 53.4184, 0.0001],
    [281.1773, 189.7791, 39.2207, 0.1210],
    [53.4184, 39.2207, 10.4683, 0.0780],
    [0.0001, 0.1210, 0.0780, 0.0148],
])


def test_closed_loop_poles_are_the_designed_ones() -> None:
    poles = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(K_O)))
    assert np.allclose(poles, np.sort_complex(np.array([-16 + 4j, -16 - 4j, -3.5 + 1j, -3.5 - 1j])), atol=1e-9)


def test_P_o_equals_the_printed_matrix_to_four_decimals() -> None:
    P = lyapunov_P(K_O)
    assert np.all(np.abs(P - P_PRINTED) <= 0.5e-4 + 1e-12), P - P_PRINTED
    A_c = closed_loop_matrix(K_O)
    assert np.allclose(A_c.T @ P + P @ A_c, -np.eye(4), atol=1e-9)


def _random_states(n: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(8, n))
    q[4] = rng.uniform(-1.2, 1.2, n)  # theta within (-pi/2, pi/2) where atan2 inverts uniquely
    q[6] = rng.uniform(2.0, 20.0, n)  # T > 0
    q[7] = q[6] + rng.normal(size=n)
    return q


def test_state_to_flat_round_trip() -> None:
    p = PVTOLConfig()
    q = _random_states(200)
    zx, zy = state_to_flat(tuple(q), p, ARRAY)
    back = np.array(flat_to_state(zx, zy, p, ARRAY))
    assert np.max(np.abs(back - q)) < 1e-9


def test_flat_input_round_trip_and_decoupling_matrix() -> None:
    p = PVTOLConfig()
    q = _random_states(200, seed=2)
    rng = np.random.default_rng(3)
    vx, vy = rng.normal(size=(2, 200)) * 50
    u1, u2 = inputs_from_flat_input(tuple(q), vx, vy, p, ARRAY)
    bx, by, M = drift_and_decoupling(tuple(q), p, ARRAY)
    assert np.max(np.abs(bx + M[0] * u1 + M[1] * u2 - vx)) < 1e-9 * 50
    assert np.max(np.abs(by + M[2] * u1 + M[3] * u2 - vy)) < 1e-9 * 50
    det = M[0] * M[3] - M[1] * M[2]
    assert np.allclose(det, p.k_t * p.k_s * q[6] ** 2 / p.m ** 2)


def test_fourth_derivative_matches_finite_difference_of_the_plant() -> None:
    """x'''' = b + M u along the nominal plant, checked by differentiating z numerically."""
    p = PVTOLConfig()
    plant = PVTOLPlant(p)
    q0 = np.array([0.1, 0.3, -0.2, 0.5, 0.2, -0.4, 12.0, 11.0])
    u = (3.0, 0.2)

    def f(q: np.ndarray) -> np.ndarray:
        return np.array(plant.rhs(tuple(q), plant.actuators(tuple(q), u), SCALAR))

    h = 1e-5
    z3 = lambda q: np.array([state_to_flat(tuple(q), p, SCALAR)[0][3], state_to_flat(tuple(q), p, SCALAR)[1][3]])  # noqa: E731
    # d/dt z''' = grad(z''') . f(q), by central differences along f
    d = f(q0)
    fd = (z3(q0 + h * d) - z3(q0 - h * d)) / (2 * h)
    bx, by, M = drift_and_decoupling(tuple(q0), p, SCALAR)
    exact = np.array([bx + M[0] * u[0] + M[1] * u[1], by + M[2] * u[0] + M[3] * u[1]])
    assert np.allclose(fd, exact, rtol=1e-7, atol=1e-6)


def test_controller_scalar_and_array_agree() -> None:
    p = PVTOLConfig()
    c = FlatLinearController(FlatLinearConfig(), p)
    q = _random_states(5, seed=4)
    ref = ((0.1, 1.0, 0.0, -0.5, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0))
    arr = c.evaluate(tuple(q), 0.0, 0.0, ref, ARRAY)
    for k in range(5):
        sc = c.evaluate(tuple(q[:, k]), 0.0, 0.0, ref, SCALAR)
        assert sc.u[0] == pytest.approx(arr.u[0][k], rel=1e-12)
        assert sc.u[1] == pytest.approx(arr.u[1][k], rel=1e-12)
        assert sc.V == pytest.approx(arr.V[k], rel=1e-12)
        assert sc.g == pytest.approx(arr.g[k], rel=1e-12)


def test_fused_controller_equals_the_reference_functions() -> None:
    """evaluate() fuses eq. (4)-(6); hold it against state_to_flat / inputs_from_flat_input / P."""
    p = PVTOLConfig()
    c = FlatLinearController(FlatLinearConfig(), p)
    K = np.array(FlatLinearConfig().K_o)
    P = lyapunov_P(FlatLinearConfig().K_o)
    q = _random_states(6, seed=11)
    rng = np.random.default_rng(3)
    for k in range(6):
        qk = tuple(float(v) for v in q[:, k])
        X = tuple(float(v) for v in rng.normal(size=5))
        Y = tuple(float(v) for v in rng.normal(size=5))
        zx, zy = state_to_flat(qk, p, SCALAR)
        ex = np.array(zx) - np.array(X[:4])
        ey = np.array(zy) - np.array(Y[:4])
        vx, vy = X[4] + K @ ex, Y[4] + K @ ey
        u1, u2 = inputs_from_flat_input(qk, vx, vy, p, SCALAR)
        V = ex @ P @ ex + ey @ P @ ey
        g = -2.0 * (np.array(X[1:]) @ P @ ex + np.array(Y[1:]) @ P @ ey)
        out = c.evaluate(qk, 0.0, 0.0, (X, Y), SCALAR)
        assert out.u[0] == pytest.approx(u1, rel=1e-11, abs=1e-9)
        assert out.u[1] == pytest.approx(u2, rel=1e-11, abs=1e-9)
        assert out.V == pytest.approx(V, rel=1e-11)
        assert out.g == pytest.approx(g, rel=1e-11, abs=1e-9)


def test_numpy_lyapunov_solve_equals_scipys() -> None:
    from scipy.linalg import solve_continuous_lyapunov

    from eatrun.model.plants.pvtol import solve_lyapunov

    rng = np.random.default_rng(3)
    for _ in range(10):
        A = rng.normal(size=(4, 4)) - 3.0 * np.eye(4)
        Q = -np.eye(4) * rng.uniform(0.5, 2.0)
        X = solve_lyapunov(A, Q)
        assert np.allclose(X, solve_continuous_lyapunov(A, Q), rtol=1e-10, atol=1e-12)
        assert np.allclose(A @ X + X @ A.T, Q, atol=1e-11)
