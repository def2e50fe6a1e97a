"""Tests for push_servo.stereo.rotation_estimator (P2 eq. 15)."""

import numpy as np
import pytest
from stereo_test_helpers import rotation_about, rotation_angle_deg, sample_box

from push_servo.stereo.rotation_estimator import (
    SlidingWindowRotationEstimator,
    estimate_R_ClW,
    fit_A_ClW,
    fit_R_ClW,
    paper_eq15_rotation,
    point_spread,
)

LOW, HIGH = np.array([0.4, -0.15, 0.05]), np.array([0.7, 0.15, 0.35])


def make_pairs(rng, R_ClW, p_ClWo, n, noise=0.0, low=LOW, high=HIGH):
    p_W = sample_box(rng, low, high, n)
    p_Cl = p_W @ R_ClW.T + p_ClWo + rng.normal(scale=noise, size=(n, 3))
    return p_W, p_Cl


@pytest.fixture
def truth(camera_pose):
    return camera_pose


def test_which_rotation_eq15_returns(truth):
    R_ClW, p_ClWo = truth
    assert rotation_angle_deg(R_ClW, R_ClW.T) > 10.0  # not symmetric
    p_W, p_Cl = make_pairs(np.random.default_rng(0), R_ClW, p_ClWo, 10)
    # Our fit is R_ClW: p_Cl = R_ClW p_W + p_ClWo.
    np.testing.assert_allclose(
        fit_R_ClW(p_WQ=p_W, p_ClQ=p_Cl), R_ClW, atol=1e-12
    )
    # The printed formula, with M = sum (A - C_A)(B - C_B)^T, is R_WCl.
    R_printed = paper_eq15_rotation(p_WQ=p_W, p_ClQ=p_Cl)
    np.testing.assert_allclose(R_printed, R_ClW.T, atol=1e-12)


def test_recovers_rotation_from_noisy_pairs(truth):
    R_ClW, p_ClWo = truth
    rng = np.random.default_rng(1)
    errors, residuals = [], []
    for _ in range(50):
        p_W, p_Cl = make_pairs(rng, R_ClW, p_ClWo, 30, noise=1e-3)
        result = estimate_R_ClW(p_WQ=p_W, p_ClQ=p_Cl, min_spread=0.02)
        errors.append(rotation_angle_deg(result.R_ClW, R_ClW))
        residuals.append(result.residual_rms)
        assert np.linalg.det(result.R_ClW) == pytest.approx(1.0)
    assert max(errors) < 1.0, max(errors)
    # Residual RMS is the 3-D noise level, sqrt(3) mm, less the fit's dofs.
    assert 1.0e-3 < np.mean(residuals) < np.sqrt(3.0) * 1e-3


def test_planar_data_is_enough(truth):
    R_ClW, p_ClWo = truth
    rng = np.random.default_rng(2)
    low, high = LOW.copy(), HIGH.copy()
    high[2] = low[2]  # tool at constant height
    p_W, p_Cl = make_pairs(rng, R_ClW, p_ClWo, 30, 1e-3, low, high)
    result = estimate_R_ClW(p_WQ=p_W, p_ClQ=p_Cl, min_spread=0.02)
    assert rotation_angle_deg(result.R_ClW, R_ClW) < 1.0


def _stretched(R_ClW):
    """A far head's nominal reconstruction near the arm: ways rotated,
    stretched 1.9 times along the depth and sheared."""
    S = np.diag([1.0, 1.0, 1.9]) + 0.15 * np.triu(np.ones((3, 3)), 1)
    return S @ R_ClW


def test_the_local_map_takes_a_stretched_reconstruction(truth):
    """Over a window that spans all three directions the map is the
    reconstruction's linear map (to the prior's pull), where the rotation
    of eq. (15) cannot take the stretch."""
    R_ClW, p_ClWo = truth
    M = _stretched(R_ClW)
    rng = np.random.default_rng(7)
    p_W = sample_box(rng, LOW, HIGH, 50)
    p_Cl = p_W @ M.T + p_ClWo + rng.normal(scale=1e-3, size=p_W.shape)
    result = estimate_R_ClW(p_WQ=p_W, p_ClQ=p_Cl, min_spread=0.01)
    error = np.linalg.norm(result.A_ClW - M) / np.linalg.norm(M)
    rotation_error = np.linalg.norm(result.R_ClW - M) / np.linalg.norm(M)
    assert error < 0.02, error
    assert rotation_error > 0.25, rotation_error
    assert result.map_residual_rms < 0.2 * result.residual_rms
    # Exact data and no prior give the map back to round-off.
    exact = p_W @ M.T + p_ClWo
    np.testing.assert_allclose(
        fit_A_ClW(p_WQ=p_W, p_ClQ=exact, R_ClW=R_ClW, prior_spread=0.0),
        M,
        atol=1e-12,
    )


def test_the_local_map_is_the_rotation_where_the_window_does_not_span(truth):
    """A push at one height spans no vertical: there the map is the
    rotation's, across it the data's."""
    R_ClW, p_ClWo = truth
    M = _stretched(R_ClW)
    rng = np.random.default_rng(8)
    high = HIGH.copy()
    high[2] = LOW[2]
    p_W = sample_box(rng, LOW, high, 50)
    p_Cl = p_W @ M.T + p_ClWo
    dut = fit_A_ClW(p_WQ=p_W, p_ClQ=p_Cl, R_ClW=R_ClW, prior_spread=0.01)
    np.testing.assert_allclose(dut @ [0, 0, 1], R_ClW @ [0, 0, 1], atol=1e-12)
    for way in ([1, 0, 0], [0, 1, 0]):
        np.testing.assert_allclose(dut @ way, M @ way, atol=0.02)


def test_refuses_collinear_data(truth):
    R_ClW, p_ClWo = truth
    rng = np.random.default_rng(3)
    s = rng.uniform(0.0, 0.3, 30)
    p_W = LOW + s[:, None] * np.array([1.0, 0.5, 0.2])
    p_W += rng.normal(scale=1e-4, size=p_W.shape)
    p_Cl = p_W @ R_ClW.T + p_ClWo
    assert point_spread(p=p_W) < 1e-3
    assert estimate_R_ClW(p_WQ=p_W, p_ClQ=p_Cl, min_spread=0.02) is None
    R_guess = rotation_about([0, 0, 1], 0.5)
    estimator = SlidingWindowRotationEstimator(initial_R_ClW=R_guess)
    for a, b in zip(p_W, p_Cl, strict=True):
        estimator.add(p_W=a, p_Cl=b)
    R, rms = estimator.estimate()[:2]
    assert not estimator.fresh
    np.testing.assert_allclose(R, R_guess)
    assert rms == np.inf


def test_sliding_window_follows_a_moved_camera(truth):
    R_ClW, p_ClWo = truth
    R_moved = rotation_about([0.3, 1.0, 0.2], np.radians(25.0)) @ R_ClW
    p_moved = p_ClWo + [0.1, -0.05, 0.02]
    rng = np.random.default_rng(4)
    window = 40
    estimator = SlidingWindowRotationEstimator(
        window_length=window, min_spread=0.02, min_pairs=10
    )
    assert estimator.estimate().residual_rms == np.inf  # nothing yet
    for a, b in zip(*make_pairs(rng, R_ClW, p_ClWo, window, 1e-3), strict=True):
        estimator.add(p_W=a, p_Cl=b)
    R, rms = estimator.estimate()[:2]
    assert estimator.fresh and rotation_angle_deg(R, R_ClW) < 1.0
    history = []
    pairs = make_pairs(rng, R_moved, p_moved, window, 1e-3)
    for a, b in zip(*pairs, strict=True):
        estimator.add(p_W=a, p_Cl=b)
        R, rms = estimator.estimate()[:2]
        history.append(rotation_angle_deg(R, R_moved))
    assert estimator.num_pairs == window
    # Starts at the old pose, ends at the new one.
    assert history[0] > 20.0
    assert history[-1] < 1.0
    assert rms < 3e-3
    # Mixed windows fit badly: the residual flags the transition.
    mixed = SlidingWindowRotationEstimator(window_length=window)
    for p_W, p_Cl in (
        make_pairs(rng, R_ClW, p_ClWo, window // 2, 1e-3),
        make_pairs(rng, R_moved, p_moved, window // 2, 1e-3),
    ):
        for a, b in zip(p_W, p_Cl, strict=True):
            mixed.add(p_W=a, p_Cl=b)
    assert mixed.estimate().residual_rms > 10 * rms


def test_min_separation_skips_a_still_robot(truth):
    R_ClW, p_ClWo = truth
    estimator = SlidingWindowRotationEstimator(min_separation=0.005)
    p_W = np.array([0.5, 0.0, 0.1])
    assert estimator.add(p_W=p_W, p_Cl=R_ClW @ p_W + p_ClWo)
    assert not estimator.add(p_W=p_W + 1e-3, p_Cl=R_ClW @ p_W + p_ClWo)
    assert not estimator.add(p_W=[np.nan, 0, 0], p_Cl=[0, 0, 1])
    assert estimator.num_pairs == 1
