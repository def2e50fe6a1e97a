"""P1 eq. (28)-(32): the Lyapunov matrix P, and the stability conditions."""

import numpy as np
import pytest

from push_servo.pushing.control_law import PolarGains
from push_servo.pushing.stability import (
    TBounds,
    check_conditions,
    closed_loop_matrix,
    condition_26,
    condition_29,
    condition_30,
    condition_30_lower_bound,
    lambda_max,
    lambda_max_p_over_bounds,
    linearised_eigenvalues,
    lyapunov_p,
    lyapunov_p_as_printed,
    measure_t_bounds,
    solve_lyapunov,
)


def _random_stable(rng):
    while True:
        g = PolarGains(*rng.uniform(0.05, 2.0, 3))
        t = dict(
            t_rho=rng.uniform(0.2, 2.0),
            t_alpha=rng.uniform(0.7, 1.3),
            t_phi=rng.uniform(0.7, 1.3),
            t_0=rng.uniform(-3.0, 3.0),
        )
        if (
            condition_29(
                gains=g,
                t_rho=t["t_rho"],
                t_alpha=t["t_alpha"],
                t_phi=t["t_phi"],
            )
            > 0.05
        ):
            return g, t


def test_closed_form_p_equals_lyapunov_solution():
    rng = np.random.default_rng(0)
    for _ in range(200):
        g, t = _random_stable(rng)
        A = closed_loop_matrix(gains=g, **t)
        P_num = solve_lyapunov(A=A)
        P = lyapunov_p(gains=g, **t)
        np.testing.assert_allclose(P, P_num, rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(A.T @ P + P @ A, -np.eye(3), atol=1e-8)
        assert np.linalg.eigvalsh(P).min() > 0.0  # positive definite


def test_printed_p12_p13_are_wrong_only_when_t0_nonzero():
    rng = np.random.default_rng(1)
    g, t = _random_stable(rng)
    t0 = dict(t, t_0=0.0)
    np.testing.assert_allclose(
        lyapunov_p_as_printed(gains=g, **t0), lyapunov_p(gains=g, **t0)
    )
    t["t_0"] = 1.5
    printed = lyapunov_p_as_printed(gains=g, **t)
    A = closed_loop_matrix(gains=g, **t)
    residual = A.T @ printed + printed @ A + np.eye(3)
    assert np.abs(residual).max() > 1e-3


def test_solve_lyapunov_with_general_q():
    rng = np.random.default_rng(2)
    A = -np.eye(4) * 2.0 + 0.3 * rng.standard_normal((4, 4))
    M = rng.standard_normal((4, 4))
    Q = M @ M.T + np.eye(4)
    P = solve_lyapunov(A=A, Q=Q)
    np.testing.assert_allclose(A.T @ P + P @ A, -Q, atol=1e-10)


def test_condition_29_is_hurwitz_and_eq_48_eigenvalues():
    rng = np.random.default_rng(3)
    for _ in range(300):
        g = PolarGains(*rng.uniform(0.05, 2.0, 3))
        t = dict(
            t_rho=rng.uniform(0.2, 2),
            t_alpha=rng.uniform(0.5, 1.5),
            t_phi=rng.uniform(0.5, 1.5),
        )
        A = closed_loop_matrix(gains=g, **t, t_0=0.0)
        eig = np.linalg.eigvals(A)
        margin = condition_29(gains=g, **t)
        if abs(margin) > 1e-6:
            assert (eig.real.max() < 0.0) == (margin > 0.0)
        ref = sorted(eig, key=lambda z: (z.real, z.imag))
        ours = sorted(
            linearised_eigenvalues(gains=g, **t),
            key=lambda z: (np.real(z), np.imag(z)),
        )
        np.testing.assert_allclose(ours, ref, atol=1e-9)


def test_condition_30_cannot_hold():
    """lambda_max(P) >= 1/(2 k_rho T_rho), so (30)'s margin is <= -1."""
    rng = np.random.default_rng(4)
    for _ in range(200):
        g, t = _random_stable(rng)
        lam = lambda_max(P=lyapunov_p(gains=g, **t))
        bound = condition_30_lower_bound(gains=g, t_rho=t["t_rho"])
        assert lam >= bound * (1 - 1e-9)
        b = TBounds(t_rho_min=t["t_rho"], t_rho_max=t["t_rho"])
        assert condition_30(gains=g, bounds=b, lambda_max_p=lam) <= -1 + 1e-9


def test_measure_t_bounds_recovers_constant_t():
    rng = np.random.default_rng(5)
    x = np.column_stack(
        [
            rng.uniform(0.1, 1.0, 50),
            rng.uniform(-1.0, 1.0, 50),
            rng.uniform(-1.0, 1.0, 50),
        ]
    )
    x[:5, 2] = 0.0  # singular samples for phi (eq. 22-23)
    T_rho, T_alpha, T_phi, T_0 = 0.6, 0.9, 1.1, 0.05
    c = 0.002
    x_bar = np.column_stack(
        [
            T_rho * x[:, 0] / c,
            T_alpha * x[:, 1],
            T_0 * x[:, 0] / c * (x[:, 2] == 0) + T_phi * x[:, 2],
        ]
    )
    g = PolarGains(0.2, 1.4, 0.6)
    m = measure_t_bounds(x_world=x, x_image=x_bar, length_unit_m=c, gains=g)
    b = m.bounds
    assert b.t_rho_min == pytest.approx(T_rho) and b.t_rho_max == pytest.approx(
        T_rho
    )
    assert b.t_alpha_min == pytest.approx(T_alpha)
    assert b.t_phi_max == pytest.approx(T_phi)
    assert b.t_0_min == pytest.approx(T_0) and b.t_0_max == pytest.approx(T_0)
    assert m.phi_singular.sum() == 5
    lam_ref = lambda_max(
        P=lyapunov_p(gains=g, t_rho=T_rho, t_alpha=T_alpha, t_phi=T_phi)
    )
    assert m.lambda_max_p_max == pytest.approx(lam_ref)
    assert lambda_max_p_over_bounds(gains=g, bounds=b) >= lam_ref


def test_conditions_report():
    g = PolarGains(0.2, 0.7, 0.4)
    b = TBounds(0.223, 0.247, 0.885, 1.070, 0.888, 1.043, 2.546, 5.193)
    out = check_conditions(
        gains=g, bounds=b, lambda_max_p=0.733, rho_bar_plus=100.0, r_bar=50.0
    )
    assert out["26"]["holds"]
    assert out["26"]["margin"] == pytest.approx(
        0.885 * 0.7 - 1.043 * 0.4 - 0.247 * 0.2
    )
    # With the paper's own lambda_max(P) = 0.733, (30) would hold ...
    assert out["30"]["holds"]
    # ... but that value is below the lower bound 1 / (2 k_rho T_rho).
    assert 0.733 < condition_30_lower_bound(gains=g, t_rho=0.247)
    assert condition_26(gains=g, bounds=b) > 0
    assert set(out) == {"26", "30", "45", "46"}
