"""Tests for push_servo.stereo.rotation_estimator (P2 eq. 15)."""

import numpy as np
import pytest
from stereo_test_helpers import rotation_about, rotation_angle_deg, sample_box

from push_servo.stereo.rotation_estimator import (
    RotationEstimate,
    SlidingWindowRotationEstimator,
    estimate_R_ClW,
    fit_depth_stretch,
    fit_R_ClW,
    paper_eq15_rotation,
    point_spread,
    spans_two_poses,
    stretch_along,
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


def _stretched_pairs(rng, R_ClW, p_ClWo, k, n=50, noise=1e-3):
    """Pairs whose camera points are stretched by ``k`` along the viewing
    ray through their centroid (a far head's nominal reconstruction)."""
    p_W, p_Cl = make_pairs(rng, R_ClW, p_ClWo, n)
    c = p_Cl.mean(axis=0)
    r = c / np.linalg.norm(c)
    p_Cl = c + (p_Cl - c) @ stretch_along(k=k, r=r)
    return p_W, p_Cl + rng.normal(scale=noise, size=p_Cl.shape), r


def test_the_servo_map_takes_the_depth_stretch(truth):
    """Stretched 1.9 times along the depth, the window gives back the
    stretch and the rotation, where eq. (15)'s rotation alone is off."""
    R_ClW, p_ClWo = truth
    rng = np.random.default_rng(7)
    p_W, p_Cl, r = _stretched_pairs(rng, R_ClW, p_ClWo, 1.9)
    R, k, r_fit = fit_depth_stretch(p_WQ=p_W, p_ClQ=p_Cl, min_spread=0.01)
    assert k == pytest.approx(1.9, rel=0.02)
    assert rotation_angle_deg(R, R_ClW) < 1.0
    np.testing.assert_allclose(r_fit, r, atol=1e-3)
    result = estimate_R_ClW(p_WQ=p_W, p_ClQ=p_Cl, min_spread=0.01)
    M = stretch_along(k=1.9, r=r) @ R_ClW
    error = np.linalg.norm(result.A_ClW - M) / np.linalg.norm(M)
    rotation_error = np.linalg.norm(result.R_ClW - M) / np.linalg.norm(M)
    assert error < 0.02, error
    assert rotation_error > 0.2, rotation_error
    assert result.map_residual_rms < 0.2 * result.residual_rms


def test_the_servo_map_is_the_rotation_unless_the_depth_is_stretched(truth):
    """A compressed depth (which only slows the loop) and a window that
    does not span the depth leave the map the rotation's."""
    R_ClW, p_ClWo = truth
    rng = np.random.default_rng(8)
    p_W, p_Cl, _ = _stretched_pairs(rng, R_ClW, p_ClWo, 0.7)
    result = estimate_R_ClW(p_WQ=p_W, p_ClQ=p_Cl, min_spread=0.01)
    np.testing.assert_array_equal(result.A_ClW, result.R_ClW)
    # Ways across the ray only: no depth seen, no stretch.
    p_W, p_Cl, r = _stretched_pairs(rng, R_ClW, p_ClWo, 1.9, noise=0.0)
    across = p_W - np.outer(
        (p_W - p_W.mean(axis=0)) @ (R_ClW.T @ r), R_ClW.T @ r
    )
    p_Cl = across @ R_ClW.T + p_ClWo
    _, k, _ = fit_depth_stretch(p_WQ=across, p_ClQ=p_Cl, min_spread=0.01)
    assert k == 1.0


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


def test_a_fit_that_leaves_most_of_its_ways_spans_two_poses():
    # The same residual is consistent for a wide window and says two head
    # poses for a small one; over max_residual it does for any window.
    rng = np.random.default_rng(3)
    unit = rng.normal(size=(30, 3))
    unit /= np.sqrt(np.mean(np.sum(unit**2, axis=1)))  # ways' RMS 1 m

    def spans(residual, ways_m):
        estimate = RotationEstimate(
            R_ClW=np.eye(3), residual_rms=residual, map_residual_rms=residual
        )
        return spans_two_poses(
            estimate=estimate,
            p_ClQ=0.7 + ways_m * unit,
            max_residual=0.02,
            max_relative_residual=0.35,
        )

    assert not spans(0.015, ways_m=0.10)
    assert spans(0.015, ways_m=0.03)
    assert spans(0.025, ways_m=1.0)
    assert not spans(0.0104, ways_m=0.03) and spans(0.0106, ways_m=0.03)
