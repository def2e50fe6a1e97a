"""Tests for push_servo.stereo.triangulation (P2 eq. 1)."""

import numpy as np
import pytest
from stereo_test_helpers import sample_box, world_to_camera

from push_servo.stereo.rig import StereoRig, project_points
from push_servo.stereo.triangulation import (
    is_triangulation_valid,
    triangulate_points,
    triangulate_points_dlt,
    triangulation_matrix,
)


@pytest.fixture
def points_Cl(camera_pose, workspace_W):
    rng = np.random.default_rng(1)
    p_WQ = sample_box(rng, *workspace_W, 200)
    return world_to_camera(p_WQ, *camera_pose)


@pytest.mark.parametrize("method", [triangulate_points, triangulate_points_dlt])
def test_exact_projections_give_the_true_point(true_rig, points_Cl, method):
    uv_l, uv_r = project_points(rig=true_rig, p_ClQ=points_Cl)
    p = method(rig=true_rig, uv_l=uv_l, uv_r=uv_r)
    assert p.shape == points_Cl.shape
    error = np.linalg.norm(p - points_Cl, axis=1)
    assert np.max(error / np.linalg.norm(points_Cl, axis=1)) < 1e-9
    # One point in, one point out.
    p0 = method(rig=true_rig, uv_l=uv_l[0], uv_r=uv_r[0])
    assert p0.shape == (3,)
    np.testing.assert_allclose(p0, points_Cl[0], rtol=1e-9)


def test_opencv_and_dlt_agree_on_noisy_pixels(true_rig, points_Cl):
    rng = np.random.default_rng(2)
    uv_l, uv_r = project_points(rig=true_rig, p_ClQ=points_Cl)
    uv_l = uv_l + rng.normal(scale=1.0, size=uv_l.shape)
    uv_r = uv_r + rng.normal(scale=1.0, size=uv_r.shape)
    p_cv = triangulate_points(rig=true_rig, uv_l=uv_l, uv_r=uv_r)
    p_dlt = triangulate_points_dlt(rig=true_rig, uv_l=uv_l, uv_r=uv_r)
    # Both are off the truth (noise) but are the same estimator.
    assert np.median(np.linalg.norm(p_cv - points_Cl, axis=1)) > 1e-4
    np.testing.assert_allclose(p_cv, p_dlt, rtol=1e-9)


def test_eq1_matrix_has_the_point_as_null_vector(true_rig, points_Cl):
    P_Cl, P_Cr = true_rig.projection_matrices()
    uv_l, uv_r = project_points(rig=true_rig, p_ClQ=points_Cl[0])
    A = triangulation_matrix(P_Cl=P_Cl, P_Cr=P_Cr, uv_l=uv_l, uv_r=uv_r)
    X_h = np.append(points_Cl[0], 1.0)
    assert np.linalg.norm(A @ X_h) < 1e-9 * np.linalg.norm(A) * 2.0
    s = np.linalg.svd(A, compute_uv=False)
    assert s[2] > 1e-6 * s[0]  # rank 3: a unique point
    # As printed (P_Cl in all four rows), the rows span {P1, P2, P3} of
    # P_Cl and the "solution" is the left camera centre, whatever the point.
    A_printed = triangulation_matrix(P_Cl=P_Cl, P_Cr=P_Cl, uv_l=uv_l, uv_r=uv_r)
    null = np.linalg.svd(A_printed)[2][-1]
    np.testing.assert_allclose(null[:3] / null[3], 0.0, atol=1e-9)


def test_error_grows_smoothly_with_pixel_noise(true_rig, points_Cl):
    rng = np.random.default_rng(4)
    uv_l, uv_r = project_points(rig=true_rig, p_ClQ=points_Cl)
    sigmas = np.array([0.1, 0.5, 1.0, 2.0])
    repeats = 10  # 2000 noisy pairs per sigma
    rms = []
    for sigma in sigmas:
        errors = []
        for _ in range(repeats):
            p = triangulate_points(
                rig=true_rig,
                uv_l=uv_l + rng.normal(scale=sigma, size=uv_l.shape),
                uv_r=uv_r + rng.normal(scale=sigma, size=uv_r.shape),
            )
            errors.append(np.sum((p - points_Cl) ** 2, axis=1))
        rms.append(np.sqrt(np.mean(errors)))
    rms = np.array(rms)
    assert np.all(np.diff(rms) > 0.0), rms
    # Roughly linear: error per pixel of noise is about constant.
    per_pixel = rms / sigmas
    assert np.max(per_pixel) / np.min(per_pixel) < 1.3, per_pixel
    # And of the size the stereo geometry predicts, z^2 / (f b) per pixel.
    z = np.median(points_Cl[:, 2])
    depth_per_pixel = z**2 / (true_rig.K_l[0, 0] * true_rig.baseline)
    assert 0.3 < per_pixel[0] / depth_per_pixel < 3.0


def test_zero_disparity_is_invalid():
    K = np.diag([500.0, 500.0, 1.0])
    K[:2, 2] = [320.0, 240.0]
    rig = StereoRig.side_by_side(K_l=K, K_r=K, baseline=0.1)
    uv = np.array([[300.0, 200.0]])
    p = triangulate_points(rig=rig, uv_l=uv, uv_r=uv)
    assert not is_triangulation_valid(rig=rig, p_ClQ=p)[0]
    # Negative disparity: the point is behind the cameras.
    p_behind = triangulate_points(rig=rig, uv_l=uv, uv_r=uv + [5.0, 0.0])
    assert not is_triangulation_valid(rig=rig, p_ClQ=p_behind)[0]
    p_good = triangulate_points(rig=rig, uv_l=uv, uv_r=uv - [25.0, 0.0])
    assert is_triangulation_valid(rig=rig, p_ClQ=p_good)[0]
    assert p_good[0, 2] == pytest.approx(500.0 * 0.1 / 25.0)
